"""Replay of recorded time series (issue 16 item 3): OpenFAST .out/.outb and CSV through the
channel map, units and axes, the main-bearing statics, the edge errors, and a round trip
through the FMU (the inputs it was fed and the speed it returned)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from openfast_io.FAST_output_reader import load_binary_output

from fmu_gearbox.studies import harness
from fmu_gearbox.studies.replay import (shaft_to_gearbox, write_openfast_binary,
                                        write_openfast_text)
from fmu_gearbox.studies.scenario import ScenarioError, parse_scenario

RPM = 2 * math.pi / 60
STEP = 2e-3
N = 11  # samples: 0 .. 0.02 s, one per communication step
NAMES = ["Time", "RotSpeed", "LSShftFxa", "LSShftFys", "LSShftFzs", "LSSGagMys", "LSSGagMzs"]
UNITS = ["s", "rpm", "kN", "kN", "kN", "kN-m", "kN-m"]


def record() -> np.ndarray:
    """A known profile: every channel distinct, non-linear in time (a sample shift shows)."""
    t = np.arange(N) * STEP
    s = np.sin(2 * np.pi * 40 * t)
    return np.column_stack([t, 20 + 0.5 * s, 300 + 20 * s, 5 + 2 * t * 100, -400 + 3 * s ** 2,
                            150 - 40 * s, -80 + 30 * np.cos(2 * np.pi * 40 * t)])


def scenario(path: Path, shaft: dict | None = None, mp: dict | None = None, **extra) -> dict:
    return {"scenario": {"duration": (N - 1) * STEP, "step": STEP},
            "flanges": {"carrier": "speed", "sun": "torque"},
            "inputs": {"sun.tau_in": {"shape": "constant", "value": -5e4},
                       "replay": {"file": str(path), "map": mp or {"carrier.w_in": "RotSpeed"},
                                  **({"shaft": shaft} if shaft is not None else {}), **extra}}}


GAUGE = {"thrust": "LSShftFxa", "shear_y": "LSShftFys", "shear_z": "LSShftFzs",
         "moment_y": "LSSGagMys", "moment_z": "LSSGagMzs", "load_position": 0.0,
         "main_bearing": "none"}


@pytest.fixture(scope="module")
def fmu(ref_fmu):
    return ref_fmu  # conftest: the reference FMU, built once per session


@pytest.mark.parametrize("ext", [".out", ".outb"])
def test_round_trip_exact_at_the_samples_units_and_axes(ext, tmp_path, fmu):
    data = record()
    path = tmp_path / f"rec{ext}"
    (write_openfast_text if ext == ".out" else write_openfast_binary)(path, NAMES, UNITS, data)
    if ext == ".out":  # the text format stores 10 significant digits (%.9E)
        data = np.vectorize(lambda x: float(f"{x:.9E}"))(data)
    else:  # exact means: against the decoded int16 values
        dec = load_binary_output(str(path))[0]
        q = (data.max(0) - data.min(0)) / 65535  # one quantisation step per channel
        assert np.all(np.abs(dec - data) <= 0.51 * q + 1e-12)
        data = dec
    scn = parse_scenario(scenario(path, GAUGE), tmp_path / "s.toml")
    r = harness.simulate(scn, fmu, progress=False)
    assert r.completed, r.messages
    # the harness feeds u(t_k-1) over the step ending at t_k (docs/scenarios.md Input timing)
    prev = np.r_[0, np.arange(N - 1)]
    expect = {"carrier.w_in": data[:, 1] * RPM,
              # shaft frame (x_s downwind, y_s lateral, z_s up) -> housing (x_h = y_s,
              # y_h = z_s, z_h = x_s); kN -> N, kN-m -> N m
              "carrier.F_x_in": data[:, 3] * 1e3, "carrier.F_y_in": data[:, 4] * 1e3,
              "carrier.F_z_in": data[:, 2] * 1e3, "carrier.M_x_in": data[:, 5] * 1e3,
              "carrier.M_y_in": data[:, 6] * 1e3}
    for k, v in expect.items():
        np.testing.assert_allclose(r.inputs[k].to_numpy(), v[prev], rtol=1e-12, atol=1e-9,
                                   err_msg=k)
    # what the FMU received: a speed-driven flange returns the applied speed
    np.testing.assert_allclose(r.df["carrier.w"].to_numpy(), expect["carrier.w_in"][prev],
                               rtol=1e-12)


def test_csv_units_from_header_or_map_and_start_offset(tmp_path):
    t = np.arange(N + 5) * STEP
    path = tmp_path / "rec.csv"
    path.write_text("# measured\ntime [ms],speed [rpm],fy\n" + "".join(
        f"{float(a) * 1e3!r},{10 + float(a)!r},{2 * float(a)!r}\n" for a in t))
    raw = scenario(path, mp={"carrier.w_in": "speed",
                             "carrier.F_y_in": {"channel": "fy", "unit": "kN", "scale": -1}},
                   start=5 * STEP)
    u = parse_scenario(raw, tmp_path / "s.toml").input_values(np.arange(N) * STEP)
    np.testing.assert_allclose(u["carrier.w_in"], (10 + t[5:]) * RPM, rtol=1e-12)
    np.testing.assert_allclose(u["carrier.F_y_in"], -2e3 * t[5:], rtol=1e-12, atol=1e-9)
    # linear interpolation between the samples
    mid = parse_scenario(raw, tmp_path / "s.toml").input_values(np.array([0.5 * STEP]))
    assert mid["carrier.w_in"][0] == pytest.approx((10 + 5.5 * STEP) * RPM, rel=1e-12)


def test_main_bearing_transfer_matches_the_hand_statics():
    """Rotor apex 3.2 m, main bearing 1.2 m upwind of the gearbox load point; weight 400 kN,
    lateral 10 kN, thrust 500 kN, tilt moment 300 kN m (about y_s), yaw moment -200 kN m."""
    F_s = np.array([[500e3], [10e3], [-400e3]])
    M_s = np.array([[300e3], [-200e3]])
    F, M = shaft_to_gearbox(F_s, M_s, -3.2, -1.2, 0.0)
    # textbook overhanging beam: weight W at overhang a outside a span L lifts the far support
    # by W a / L; a couple C at the tip is reacted by the pair C / L
    a, L = 2.0, 1.2
    assert F[1, 0] == pytest.approx(400e3 * a / L - 300e3 / L, rel=1e-12)
    # the same by solving the shaft's balance: unknown radial reactions R1 (main bearing,
    # z = -1.2) and R2 (gearbox, z = 0), forces and moments about the housing x and y axes
    for i, (Fi, Mi) in enumerate(((10e3, -200e3), (-400e3, 300e3))):
        # x-forces give moments about y: +z F_x; y-forces about x: -z F_y
        lev = 1.0 if i == 0 else -1.0
        A = np.array([[1.0, 1.0], [lev * -1.2, 0.0]])
        b = -np.array([Fi, Mi + lev * -3.2 * Fi])
        R1, R2 = np.linalg.solve(A, b)
        assert F[i, 0] == pytest.approx(-R2, rel=1e-12)
    assert F[2, 0] == 0.0 and np.all(M == 0.0)
    F, _ = shaft_to_gearbox(F_s, M_s, -3.2, -1.2, 0.25)
    assert F[2, 0] == pytest.approx(125e3)
    # no main bearing: everything to the gearbox, the moment carried over the 3.2 m lever
    F, M = shaft_to_gearbox(F_s, M_s, -3.2, None, 1.0)
    assert F[:, 0] == pytest.approx([10e3, -400e3, 500e3])
    assert M[:2, 0] == pytest.approx([300e3 + 3.2 * -400e3, -200e3 - 3.2 * 10e3])


def test_moment_share_blends_two_balanced_limits():
    """moment_to_gearbox s: s = 1 is the no-main-bearing transfer; any s balances the shaft,
    with the main bearing (force only, at z = -1.2 m) taking the rest. Balance solved here
    from the free body of the shaft, not from the function."""
    F_s = np.array([[500e3], [10e3], [-400e3]])
    M_s = np.array([[300e3], [-200e3]])
    F1, M1 = shaft_to_gearbox(F_s, M_s, -3.2, -1.2, 0.0, 1.0)
    Fr, Mr = shaft_to_gearbox(F_s, M_s, -3.2, None, 0.0)
    assert np.allclose(F1, Fr, rtol=1e-12) and np.allclose(M1, Mr, rtol=1e-12)
    F, M = shaft_to_gearbox(F_s, M_s, -3.2, -1.2, 0.0, 0.4)
    assert abs(M[0, 0]) > 1e3  # the gearbox does carry a moment now
    # applied load in the housing frame (x <- y_s, y <- z_s): force at z = -3.2, moment M_a
    Fa = np.array([10e3, -400e3, 0.0])
    Ma = np.array([300e3, -200e3, 0.0])
    R_mb = Fa - F[:, 0]                     # main bearing: the rest of the radial force
    R_mb[2] = 0.0
    lever = lambda z, f: np.cross([0.0, 0.0, z], f)
    # moment balance about the gearbox load point: applied = gearbox moment + main bearing's
    lhs = Ma + lever(-3.2, Fa)
    rhs = M[:, 0] + lever(-1.2, R_mb)
    assert lhs[:2] == pytest.approx(rhs[:2], rel=1e-12, abs=1e-6)


def test_shaft_block_through_the_scenario(tmp_path):
    data = record()
    path = tmp_path / "rec.out"
    write_openfast_text(path, NAMES, UNITS, data)
    sh = dict(GAUGE, load_position=-3.2, main_bearing=-1.2)
    u = parse_scenario(scenario(path, sh), tmp_path / "s.toml").input_values(np.array([0.0]))
    Fy, Mx = data[0, 4] * 1e3, data[0, 5] * 1e3
    assert u["carrier.F_y_in"][0] == pytest.approx((-2.0 * Fy - Mx) / 1.2, rel=1e-12)
    assert u["carrier.F_z_in"][0] == 0.0 and u["carrier.M_x_in"][0] == 0.0


def test_errors_unknown_unit_missing_channel_speed_and_torque(tmp_path):
    data = record()
    bad = tmp_path / "bad.out"
    write_openfast_text(bad, NAMES, ["s", "furlong/fortnight"] + UNITS[2:], data)
    with pytest.raises(ScenarioError, match=r"map.'carrier.w_in'.*'RotSpeed' unit "
                                            r"'furlong/fortnight' is unknown \(rule: one of"):
        parse_scenario(scenario(bad), tmp_path / "s.toml")
    good = tmp_path / "rec.out"
    write_openfast_text(good, NAMES, UNITS, data)
    with pytest.raises(ScenarioError, match=r"shaft moment_y.*channel 'LSSTipMys' not in file "
                                            r"rec.out \(rule: one of"):
        parse_scenario(scenario(good, dict(GAUGE, moment_y="LSSTipMys")), tmp_path / "s.toml")
    with pytest.raises(ScenarioError, match=r"both carrier.w_in and carrier.tau_in are mapped "
                                            r"\(rule: never a speed and a torque"):
        parse_scenario(scenario(good, mp={"carrier.w_in": "RotSpeed",
                                          "carrier.tau_in": "LSSGagMys"}), tmp_path / "s.toml")
    with pytest.raises(ScenarioError, match=r"'RotSpeed' unit 'rpm' is rad/s, not N.m"):
        parse_scenario(dict(scenario(good, mp={"sun.tau_in": "RotSpeed",
                                               "carrier.w_in": "RotSpeed"}),
                            ), tmp_path / "s.toml")
    with pytest.raises(ScenarioError, match=r"covers \[0.0, 0.02\] s.*must cover"):
        parse_scenario(scenario(good, start=0.01), tmp_path / "s.toml")
    with pytest.raises(ScenarioError, match=r"main_bearing = 0.5 m \(rule: 'none' or a position"):
        parse_scenario(scenario(good, dict(GAUGE, main_bearing=0.5)), tmp_path / "s.toml")


def test_parquet_units_from_the_map_or_an_error(tmp_path):
    import pandas as pd
    t = np.arange(N) * STEP
    path = tmp_path / "rec.parquet"
    pd.DataFrame({"time [s]": t, "w": 15 + t, "tq [kN.m]": 100 + t}).to_parquet(path)
    raw = scenario(path, mp={"carrier.w_in": {"channel": "w", "unit": "rpm"}})
    u = parse_scenario(raw, tmp_path / "s.toml").input_values(t)
    np.testing.assert_allclose(u["carrier.w_in"], (15 + t) * RPM, rtol=1e-12)
    with pytest.raises(ScenarioError, match=r"channel 'w' of file rec.parquet has no unit"):
        parse_scenario(scenario(path, mp={"carrier.w_in": "w"}), tmp_path / "s.toml")
    with pytest.raises(ScenarioError, match=r"unit = 'rpm' but file rec.parquet gives tq in "
                                            r"'kN.m'"):
        parse_scenario(scenario(path, mp={"carrier.w_in": {"channel": "tq", "unit": "rpm"}}),
                       tmp_path / "s.toml")
