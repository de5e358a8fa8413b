"""Scenarios (issue 5): every shipped scenario's CI variant through the FMU with physical
checks, the harness's stop-time check and its timing against an independent standard master
(issue 18), and the schema's validation errors. The run command end to end with its files:
tests/test_cli_e2e.py.

Oracles are independent of the harness's own summary code: the static mesh force from the gear
data by hand (SPEC §9), torque balance and load sharing computed here from the raw result
columns over whole mesh cycles, the profile shapes from their definitions.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fmu_gearbox.studies import harness
from fmu_gearbox.studies.scenario import ScenarioError, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
RPM = 2 * math.pi / 60
RATIO = 1 + 89 / 19


def static_force(carrier_torque: float) -> float:
    """Static normal mesh force of the reference stage by hand: m_n 16 mm, 20 deg, 7 deg,
    z_s 19, 3 planets. F_n = T_s / (N r_bs cos beta_b)."""
    beta, an = math.radians(7.0), math.radians(20.0)
    at = math.atan(math.tan(an) / math.cos(beta))
    r_bs = 19 * 0.016 / math.cos(beta) / 2 * math.cos(at)
    beta_b = math.atan(math.tan(beta) * math.cos(at))
    return carrier_torque / RATIO / (3 * r_bs * math.cos(beta_b))


def cycle_window(df, t0: float, t1: float):
    """Rows of [t0, t1) cut to whole mesh cycles of the carrier angle (2 pi / 89 each)."""
    phi = df["carrier.phi"].to_numpy()
    t = df.index.to_numpy()
    i0 = np.searchsorted(t, t0)
    k = math.floor((np.interp(t1, t, phi) - phi[i0]) / (2 * math.pi / 89))
    assert k >= 2, "window shorter than two mesh cycles"
    i1 = np.searchsorted(phi, phi[i0] + k * 2 * math.pi / 89)
    return df.iloc[i0:i1]


@pytest.fixture(scope="session")
def fmu(ref_fmu):
    return ref_fmu  # conftest: the reference FMU, built once per session


@pytest.fixture(scope="session")
def ci_runs(fmu):
    runs = {}
    for name in ("trapezoid_20rpm", "constant_20rpm", "startup", "estop", "grid_loss"):
        scn = load_scenario(SCEN / f"{name}.toml", ci=True)
        runs[name] = harness.simulate(scn, fmu, progress=False)
    return runs


# ------------------------------------------------------------------ shipped scenarios

@pytest.mark.parametrize("name", ["trapezoid_20rpm", "constant_20rpm", "startup", "estop",
                                  "grid_loss"])
def test_ci_variant_completes(ci_runs, name):
    r = ci_runs[name]
    assert r.completed, (r.t_end, r.messages, r.error)
    assert r.t_end == pytest.approx(r.scenario.duration)
    assert np.all(np.isfinite(r.df.to_numpy()))


@pytest.mark.parametrize("name,window,torque", [
    ("trapezoid_20rpm", (0.2, 0.36), 3e5),   # second part of the 20 rpm plateau
    ("constant_20rpm", (0.05, 0.2), 3e5),
    ("startup", (1.25, 1.5), None),          # held end of the CI slice
])
def test_steady_window_balances(ci_runs, name, window, torque):
    df = ci_runs[name].df
    w = cycle_window(df, *window)
    tc, ts, tr = (w[c].mean() for c in ("carrier.tau", "sun.tau", "ring.tau"))
    # inertia-free steady state: the three external torques balance, carrier = ratio x sun
    assert abs(tc + ts + tr) < 2e-3 * abs(tc)
    assert -tc / (RATIO * ts) == pytest.approx(1.0, abs=2e-3)
    if torque is not None:
        assert tc == pytest.approx(torque, rel=2e-3)
    f_stat = static_force(abs(ts) * RATIO)
    for m in ("sp", "rp"):
        means = np.array([w[f"mesh.{m}[{j}].F_n"].mean() for j in (1, 2, 3)])
        assert means == pytest.approx(f_stat, rel=5e-3)
        # tuned, errorless set: equal load sharing on cycle means
        assert means.max() / means.mean() == pytest.approx(1.0, abs=5e-3)
    assert df["kpi.K_gamma"].loc[window[0]:window[1]].max() < 1.05


def test_summary_agrees_with_independent_checks(ci_runs):
    s = harness.summarize_run(ci_runs["constant_20rpm"])
    assert s["static_mesh_force"] == pytest.approx(static_force(3e5), rel=1e-9)
    (w,) = s["steady_windows"]
    assert abs(w["torque_balance_residual"]) < 2e-3
    assert w["K_gamma"] == pytest.approx(1.0, abs=5e-3)
    assert abs(w["power_balance_residual"]) < 1e-2
    for m in s["meshes"].values():
        assert m["separations"] == 0 and m["back_flank_contacts"] == 0
        assert 1.0 <= m["dynamic_factor"] < 1.2


def trapezoid_speed(t):
    """Seed 004 trapezoid by its definition: 0 -> 20 rpm in 0.04 s, 0.32 s, -> 0 in 0.04 s."""
    return 20 * RPM * np.clip(np.minimum(t / 0.04, (0.4 - t) / 0.04), 0.0, 1.0)


def test_trapezoid_speeds_follow_the_profile_one_step_late(ci_runs):
    """A standard master sets u(t_k) before doStep(t_k, h); the FMU's linear input hold ramps
    from the previous point's value, so the speed it applies is the profile one communication
    step late (and u(0) over the first step); speed/speed keeps the exact ratio."""
    r = ci_runs["trapezoid_20rpm"]
    t = r.df.index.to_numpy()
    w = trapezoid_speed(np.maximum(t - r.scenario.step, 0.0))
    assert np.abs(r.df["carrier.w"].to_numpy() - w).max() < 1e-12
    assert np.abs(r.df["sun.w"].to_numpy() - RATIO * w).max() < 1e-11
    # inputs.csv holds what the FMU applied, the same delayed samples
    assert np.abs(r.inputs["carrier.w_in"].to_numpy() - w).max() < 1e-12
    # full load from the initial twist at rest, during the ramps and at speed
    assert r.df["carrier.tau"].iloc[0] == pytest.approx(3e5, rel=1e-9)
    assert r.df["carrier.tau"].min() > 0.9 * 3e5 and r.df["carrier.tau"].max() < 1.1 * 3e5


def standard_master(fmu, start_values: dict, t: np.ndarray, inputs: dict, outputs: list):
    """The independent standard master: fmpy.simulate_fmu with an input array of the samples
    u(t_k) on the grid t (fmpy sets u(t_k) before doStep(t_k, h), u(0) in initialization)."""
    from fmpy import simulate_fmu

    arr = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in inputs])
    arr["time"] = t
    for n, v in inputs.items():
        arr[n] = v
    return simulate_fmu(str(fmu), start_time=0.0, stop_time=float(t[-1]),
                        output_interval=float(t[1] - t[0]), start_values=start_values,
                        input=arr, output=outputs)


@pytest.mark.parametrize("case", ["trapezoid_20rpm", "trapezoid_zero_hold", "estop"])
def test_harness_agrees_with_a_standard_master_without_shift(ci_runs, fmu, case):
    """Issue 18 item 7: the harness used to feed u(t_k+1) at t_k, and fmpy's command line
    reproduced its results one step late. Now the harness is a standard master: its results
    equal fmpy.simulate_fmu fed the profile samples (built here from the profiles'
    definitions) at the same times, for the linear and the zero-order input hold, and for a
    torque/torque case; compared one step shifted they differ."""
    t = np.arange(401) * 1e-3
    if case == "estop":  # the CI variant: 0.6 s, both flanges torque-driven
        r = ci_runs["estop"]
        t = np.arange(601) * 1e-3
        sv = {"carrier.mode": 2, "sun.mode": 2, "carrier.J_ext": 1.0e7, "sun.J_ext": 3.5e4,
              "init.carrier_w": 20 * RPM, "init.carrier_tau": 1.05e6, "init.sun_tau": -184722.22}
        u = {"carrier.w_in": np.full_like(t, 20 * RPM), "sun.w_in": np.zeros_like(t),
             "carrier.tau_in": np.interp(t, [0.0, 0.15, 0.65, 1.15],
                                         [1.05e6, 1.05e6, 5.0e5, 0.0]),
             "sun.tau_in": np.interp(t, [0.0, 0.10, 0.12, 0.50, 0.80],
                                     [-184722.22, -184722.22, 0.0, 0.0, -2.0e5])}
    else:
        extra = {"solver.input_hold": 0} if case == "trapezoid_zero_hold" else {}
        r = ci_runs["trapezoid_20rpm"] if not extra else harness.simulate(
            load_scenario(SCEN / "trapezoid_20rpm.toml", ci=True), fmu, progress=False,
            extra_start_values=extra)
        sv = {"carrier.mode": 1, "sun.mode": 1, "init.tau_twist": 3e5, "damping.ratio": 0.005,
              "init.carrier_w": 0.0, "init.sun_w": 0.0} | extra
        w = trapezoid_speed(t)
        u = {"carrier.w_in": w, "sun.w_in": RATIO * w, "carrier.tau_in": np.zeros_like(t),
             "sun.tau_in": np.zeros_like(t)}
    assert r.completed
    cols = list(r.df.columns)
    ref = standard_master(fmu, sv, t, u, cols)
    assert np.array_equal(ref["time"], r.df.index.to_numpy())
    a, b = r.df.to_numpy(), np.column_stack([ref[c] for c in cols])
    scale = np.abs(b).max(axis=0) + 1e-30
    assert (np.abs(a - b) / scale).max() < 1e-9
    shifted = (np.abs(a[1:] - b[:-1]) / scale).max(axis=0)
    assert shifted[cols.index("sun.tau")] > 1e-3  # the timing is visible in the results


def test_the_fmu_binary_takes_no_input_derivatives(fmu):
    """Why the harness offers no input derivatives: pythonfmu 0.7.0's binary (cppfmu's
    fmi_functions.cpp) answers fmi2SetRealInputDerivatives with fmi2Error ('FMI function not
    supported'), and the FMU declares canInterpolateInputs = false accordingly."""
    from ctypes import c_double, c_int, c_uint

    from fmpy import extract, read_model_description
    from fmpy.fmi1 import calloc, free
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                           fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)

    md = read_model_description(str(fmu))
    assert not md.coSimulation.canInterpolateInputs
    vr = {v.name: v.valueReference for v in md.modelVariables}["carrier.w_in"]
    log = []
    # own callbacks, not fmpy's default logger: that one goes through a process-wide proxy
    # that an earlier simulate_fmu(logger=...) in this process may have pointed elsewhere
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: log.append(msg))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
    s.instantiate(loggingOn=True, callbacks=cb)
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        status = s.dll.fmi2SetRealInputDerivatives(s.component, (c_uint * 1)(vr), 1,
                                                    (c_int * 1)(1), (c_double * 1)(1.0))
        assert status == 3  # fmi2Error
        assert any(b"not supported: fmi2SetRealInputDerivatives" in m for m in log), log
        s.doStep(0.0, 1e-3)  # and the instance carries on
    finally:
        s.terminate()
        s.freeInstance()


def test_estop_shows_torque_reversal_separation_and_back_flank_contact(ci_runs):
    r = ci_runs["estop"]
    s = harness.summarize_run(r)
    f_stat = static_force(1.05e6)
    assert r.df["carrier.tau"].iloc[0] == pytest.approx(1.05e6, rel=1e-3)
    assert r.df["carrier.tau"].min() < -0.3e6  # gear torque reversed by the spring-back
    assert r.df["sun.tau"].max() > 0.3 * 184.7e3
    for key, m in s["meshes"].items():
        assert m["separations"] >= 1, key
        assert m["back_flank_contacts"] >= 1, key
        assert m["back_flank_peak"] < -0.5 * f_stat, key  # real back-flank load, not noise
        assert m["first_separation"] > 0.1  # only after the generator trip at 0.1 s
    f = r.df["mesh.sp[1].F_n"]
    assert (f.loc[:0.1] > 0.9 * f_stat).all()  # rated drive-flank load before the trip


def test_grid_loss_overspeeds_and_rattles(ci_runs):
    r = ci_runs["grid_loss"]
    w = r.df["carrier.w"]
    assert w.iloc[0] == pytest.approx(20 * RPM, rel=1e-9)
    # J_eff = 1e7 + ratio^2 3.5e4: Omega' ~ 1.05e6 / 1.113e7 before the pitch reacts at 0.6 s
    acc = (w.iloc[-1] - w.loc[:0.12].iloc[-1]) / (r.df.index[-1] - 0.12)
    assert acc == pytest.approx(1.05e6 / (1e7 + RATIO ** 2 * 3.5e4), rel=0.1)
    assert min(m["back_flank_contacts"] for m in
               harness.summarize_run(r)["meshes"].values()) >= 1


# ------------------------------------------------------------------ harness checks
# (the run command and its files end to end: tests/test_cli_e2e.py)

def test_run_that_stops_early_is_reported(tmp_path, fmu):
    """The scenario loader already rejects a negative Young's modulus; passed straight to the
    FMU it fails initialization, doStep is discarded and fmpy returns a truncated result
    without raising: the harness must see that and say why."""
    scn = parse_scenario(base(scenario={"duration": 0.05}), tmp_path / "bad.toml")
    bad = {"material.youngs_modulus": -2.06e11}
    r = harness.simulate(scn, fmu, progress=False, extra_start_values=bad)
    assert not r.completed and r.t_end < 0.05
    assert any("initialization failed" in m and "youngs_modulus" in m for m in r.messages), \
        r.messages
    with pytest.raises(harness.IncompleteRun, match="stopped at t = 0"):
        harness.run(scn, fmu, progress=False, extra_start_values=bad)


def test_fmu_from_other_sources_is_refused(tmp_path, fmu):
    """A shifted variable table (FMU built from other sources) must not run silently."""
    from fmpy import read_model_description

    harness.check_interface(fmu, read_model_description(str(fmu)))  # the real one passes
    md = read_model_description(str(fmu))
    a, b = md.modelVariables[0], md.modelVariables[1]
    a.valueReference, b.valueReference = b.valueReference, a.valueReference
    with pytest.raises(Exception, match="differ from this fmu_gearbox"):
        harness.check_interface(fmu, md)


def test_fmu_is_reused_by_content_stamp(tmp_path):
    out = tmp_path / "gb.fmu"
    harness.ensure_fmu(harness.DEFAULT_CONFIG, out=out, quiet=True)
    stamp = out.with_name(out.name + ".sha256").read_text().strip()
    assert stamp == harness.source_digest(harness.DEFAULT_CONFIG)
    mtime = out.stat().st_mtime_ns
    harness.ensure_fmu(harness.DEFAULT_CONFIG, out=out, quiet=True)
    assert out.stat().st_mtime_ns == mtime  # reused, not rebuilt


# ------------------------------------------------------------------ profiles and schema

def base(**over) -> dict:
    raw = {"scenario": {"duration": 0.4, "step": 1e-3},
           "inputs": {"carrier.w_in": {"shape": "constant", "value": 2.0},
                      "sun.tau_in": {"shape": "constant", "value": -5e4}}}
    for k, v in over.items():
        raw[k] = v
    return raw


def test_profiles_shapes_units_and_rigid_ratio():
    raw = base(flanges={"carrier": "speed", "sun": "speed"},
               parameters={"init.tau_twist": 3e5},
               inputs={"carrier.w_in": {"shape": "trapezoid", "unit": "rpm", "peak": 20,
                                        "rise": 0.04, "hold": 0.32, "fall": 0.04},
                       "sun.w_in": {"shape": "rigid"}})
    scn = parse_scenario(raw)
    t = np.array([0.0, 0.02, 0.04, 0.2, 0.38, 0.4, 0.5])
    u = scn.input_values(t)
    w = 20 * RPM
    assert u["carrier.w_in"] == pytest.approx([0, w / 2, w, w, w / 2, 0, 0], abs=1e-12)
    assert np.array_equal(u["sun.w_in"], (1 + 89 / 19) * u["carrier.w_in"])
    assert scn.start_values()["init.carrier_w"] == 0.0
    # cycloidal transition: same end points, zero slope at both ends, half way at mid-ramp
    cyc = parse_scenario(base(inputs={
        "carrier.w_in": {"shape": "ramp", "initial": 1.0, "final": 3.0, "start": 0.1,
                         "duration": 0.2, "transition": "cycloidal"},
        "sun.tau_in": {"shape": "step", "initial": 0.0, "final": -2.0, "time": 0.25,
                       "unit": "kN.m"}})).input_values(np.array([0.1, 0.1001, 0.2, 0.2999,
                                                                  0.3, 0.26]))
    c = cyc["carrier.w_in"]
    assert c[0] == 1.0 and c[4] == 3.0 and c[2] == pytest.approx(2.0)
    assert c[1] - 1.0 < 1e-6 and 3.0 - c[3] < 1e-6  # flat ends (slope 0)
    assert cyc["sun.tau_in"][[2, 5]] == pytest.approx([0.0, -2000.0])


def test_csv_profile_converts_units_at_the_edge(tmp_path):
    csv = tmp_path / "rotor.csv"
    csv.write_text("# recorded rotor speed\ntime [ms],carrier.w_in [rpm]\n0,10\n200,20\n400,20\n")
    raw = base(inputs={"carrier.w_in": {"shape": "csv", "file": str(csv)},
                       "sun.tau_in": {"shape": "constant", "value": -5e4}})
    scn = parse_scenario(raw, tmp_path / "s.toml")
    u = scn.input_values(np.array([0.0, 0.1, 0.3]))["carrier.w_in"]
    assert u == pytest.approx([10 * RPM, 15 * RPM, 20 * RPM], rel=1e-12)


@pytest.mark.parametrize("raw,field", [
    (base(bogus=1), "bogus"),
    (base(scenario={"duration": 0.4, "stpe": 1e-3}), "stpe"),
    (base(scenario={"duration": -0.4}), "duration = -0.4"),
    (base(scenario={"duration": 0.4, "step": 0.3}), "duration = 0.4"),
    (base(inputs={"carrier.w_in": {"shape": "constant", "value": 2.0}}), "sun.tau_in"),
    (base(inputs={"carrier.w_in": {"shape": "constant", "value": 2.0, "peak": 3},
                  "sun.tau_in": {"shape": "constant", "value": -5e4}}), "peak"),
    (base(inputs={"carrier.w_in": {"shape": "sine", "value": 2.0},
                  "sun.tau_in": {"shape": "constant", "value": -5e4}}), "shape = 'sine'"),
    (base(inputs={"carrier.w_in": {"shape": "constant", "value": 2.0, "unit": "N.m"},
                  "sun.tau_in": {"shape": "constant", "value": -5e4}}), "unit = 'N.m'"),
    (base(inputs={"carrier.w_in": {"shape": "constant", "value": 2.0},
                  "sun.tau_in": {"shape": "constant", "value": -5e4},
                  "sun.w_in": {"shape": "constant", "value": 1.0}}), "sun.w_in"),
    (base(parameters={"sun.J_ext_typo": 20.0}), "sun.J_ext_typo"),
    (base(parameters={"sun.J_ext": "big"}), "sun.J_ext"),
    (base(parameters={"carrier.mode": 2}), "carrier.mode"),
    (base(parameters={"init.carrier_w": 1.0}), "init.carrier_w"),
    (base(flanges={"carrier": "speedy"}), "carrier = 'speedy'"),
    (base(ci={"duration": 0.1, "durration": 1}), "durration"),
    (base(ci={"duration": -1.0}), "duration = -1.0"),
    (base(plots={"spectrum": "mesh.sp[9].F_n"}), "spectrum"),
    (base(scenario={"duration": 0.4, "outputs": ["mesh.xx[*].F_n"]}), "mesh.xx[*].F_n"),
])
def test_malformed_scenarios_name_the_field(raw, field):
    with pytest.raises(ScenarioError) as e:
        parse_scenario(raw, Path("bad.toml"), ci="ci" in raw)
    assert field in str(e.value), str(e.value)
    assert "rule" in str(e.value) or "unknown" in str(e.value)


@pytest.mark.parametrize("body,field", [
    ("time [s],carrier.w_in [rpm]\n0,1\n0.3,2\n0.2,3\n0.4,3\n", "not monotonic"),
    ("time [s],carrier.w_in\n0,1\n0.4,2\n", "has no unit"),
    ("time [s],carrier.w_in [N.m]\n0,1\n0.4,2\n", "unit = 'N.m'"),
    ("time [s],carrier.w_in [rpm]\n0,1\n0.2,2\n", "must cover"),
    ("time [s],rotor [rpm]\n0,1\n0.4,2\n", "column 'carrier.w_in' not in header"),
])
def test_malformed_csv_names_the_problem(tmp_path, body, field):
    csv = tmp_path / "in.csv"
    csv.write_text(body)
    raw = base(inputs={"carrier.w_in": {"shape": "csv", "file": str(csv)},
                       "sun.tau_in": {"shape": "constant", "value": -5e4}})
    with pytest.raises(ScenarioError) as e:
        parse_scenario(raw, tmp_path / "s.toml")
    assert field in str(e.value) and "carrier.w_in" in str(e.value), str(e.value)


def test_shipped_scenarios_validate_in_both_variants():
    for f in sorted(SCEN.glob("*.toml")):
        for ci in (False, True):
            s = load_scenario(f, ci=ci)
            assert s.duration > 0 and s.description


def test_ci_variant_overrides_duration_and_inputs():
    full = load_scenario(SCEN / "startup.toml")
    ci = load_scenario(SCEN / "startup.toml", ci=True)
    assert full.duration == 25.0 and ci.duration == 1.5 and ci.name == "startup_ci"
    assert ci.start_values()["init.carrier_w"] == pytest.approx(12 * RPM)
    assert full.start_values()["init.carrier_w"] == pytest.approx(5 * RPM)


PROBE = """
import gc, sys
from ctypes import c_double, c_int, c_uint
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmu_gearbox.studies import harness
from fmu_gearbox.studies.scenario import load_scenario

fmu = sys.argv[1]
scn = load_scenario(harness.REPO / "scenarios" / "constant_20rpm.toml", ci=True)
assert harness.simulate(scn, fmu, progress=False).completed
gc.collect()  # simulate_fmu's logger callback is gone now
md = read_model_description(fmu)
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="later")
s.instantiate(loggingOn=True)  # fmpy's default callbacks, through its logger proxy
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
vr = {v.name: v.valueReference for v in md.modelVariables}["carrier.w_in"]
# the FMU logs an error message for this call
s.dll.fmi2SetRealInputDerivatives(s.component, (c_uint * 1)(vr), 1, (c_int * 1)(1),
                                  (c_double * 1)(1.0))
s.terminate()
s.freeInstance()
print("done")
"""


def test_a_later_fmu_with_fmpys_default_logger_survives_a_harness_run(fmu):
    """fmpy's native logger proxy has one process-wide target; simulate_fmu(logger=...)
    points it at a callback that dies with the run. Without harness.restore_fmpy_logger the
    next FMU with fmpy's default callbacks crashed the process (SIGSEGV) at its first log
    message. In a subprocess, so that a crash is a failed assertion."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", PROBE, str(fmu)], env=env, capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    assert p.stdout.strip().endswith("done")
    assert "not supported: fmi2SetRealInputDerivatives" in p.stdout + p.stderr
