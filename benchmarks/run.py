#!/usr/bin/env python3
"""Performance benchmark (issue 7): prints a table and writes benchmarks/results.json.

    python benchmarks/run.py [--repeat 5] [--also-h 2e-4] [-o results.json]
    python benchmarks/run.py --quick      # smoke run: every part once, small (~30 s)

For the 2.2 MW reference stage at the default internal step:
* the seed 004 trapezoid (0.4 s) and a 5 s rated constant-speed case (20 rpm, 1.05 MN m):
  real-time factor (simulated / wall), internal steps per second, peak memory;
* the same cases through the FMU with fmpy (FMU2Slave, 1 ms communication step, 10 outputs
  read per step) -> FMU overhead = FMU wall / direct wall - 1, in the same run;
* the same equations given to scipy.integrate.solve_ivp (Radau, BDF, LSODA, with Jacobian) on a
  3-mesh-cycle window, at the accuracy our default step reaches against a fine reference
  (h/32): speed ratio = solve_ivp wall / ours, median over back-to-back pairs;
* instantiate + initialize time of the FMU, in process and in a fresh process;
* the floor of the FMU overhead: the same master loop on an empty pythonfmu slave;
* campaign throughput: the rated case through the FMU in one process per core at once;
* a row for the rated case at a non-default step (--also-h, default 2e-4 s) for comparison;
* issue 19: the realistic config with the flexible ring (and with the rigid ring) through the
  FMU, libcosimpy against fmpy (masters.py), a Dask
  campaign on 1 and os.cpu_count() workers (campaign.py: the cases through harness.simulate,
  the FMU loaded once per worker process), and the accuracy targets (the
  step-convergence criterion at the default step, convergence.py, and ``fmu_gearbox regress``);
* the issue's targets against these numbers (issue 19's, then issue 7's), each with met / not
  met and, when unmet, the reason in numbers.
``--quick`` runs every part once on short cases (rated case 0.2 s, one repeat, 0.3 mesh cycles and
one tolerance for solve_ivp, no extra-step rows, the FMU built in a temporary folder): it checks
that the benchmark works, its numbers mean nothing, and it writes a file only with ``-o``.
Medians over --repeat runs (direct, FMU and empty-FMU runs interleaved; cases shorter than 2 s
get proportionally more direct/FMU pairs); the FMU overhead is the median over back-to-back
pairs; all ratios from the same run; the machine is described. Where the time of a step goes:
benchmarks/breakdown.py.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import tracemalloc
from math import pi
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from fmu_gearbox.config import load_raw, normalize_units, parse_config  # noqa: E402
from fmu_gearbox.analysis.damping import build_model  # noqa: E402
from fmu_gearbox.sim.solver import FlangeInputs, Simulator  # noqa: E402
from fmu_gearbox.units import rpm_to_rad_s  # noqa: E402

W20 = rpm_to_rad_s(20.0)
RATIO = 1 + 89 / 19  # carrier-to-sun speed ratio of the reference stage (z_r / z_s = 89 / 19)
OUTS = ("mesh.sp[1].F_n", "mesh.sp[2].F_n", "mesh.sp[3].F_n", "mesh.rp[1].F_n",
        "mesh.rp[2].F_n", "mesh.rp[3].F_n", "bearing.p[1].F_r", "bearing.p[1].F_t",
        "carrier.tau", "sun.w")


def machine() -> dict:
    cpu = platform.processor()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba
    import scipy
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__,
            "platform": platform.platform()}


def cases(ratio: float, rated_duration: float = 5.0):
    """(name, duration, flange modes, start values, input function t -> dict)."""
    def trap(t):
        w = W20 * min(t / 0.04, 1.0, max(0.0, (0.4 - t) / 0.04))
        return {"carrier_w": w, "sun_w": ratio * w}
    rated = -1.05e6 / ratio
    return [
        ("trapezoid (seed 004, 0.4 s)", 0.4, ("speed", "speed"), {"tau_start": 3e5}, trap),
        (f"rated 20 rpm, 1.05 MN m ({rated_duration:g} s)", rated_duration, ("speed", "torque"), {},
         lambda t: {"carrier_w": W20, "sun_tau": rated}),
    ]


FLEX_CONFIG = ROOT / "configs" / "wt_2p2MW_stage1_flexring.toml"


def model_for(modes, slices=None, config=None):
    """The reference stage (or ``config``) with the flange modes (carrier, sun) and optionally
    mesh.slices."""
    raw = normalize_units(load_raw(config or ROOT / "configs" / "wt_2p2MW_stage1.toml"))
    raw["flanges"]["carrier"]["mode"], raw["flanges"]["sun"]["mode"] = modes
    if slices is not None:
        raw["mesh"]["slices"] = slices
    return build_model(parse_config(raw))


def direct(model, duration, start, prof, dt=1e-3, trace=False, h=None):
    """Wall time [s] and internal steps of a direct run; with trace, the peak traced memory
    [MB] instead of a meaningful time (tracemalloc slows Python down)."""
    sim = Simulator(model, h=h)
    sim.initialize(0.0, FlangeInputs(**prof(0.0)), tau_start=start.get("tau_start", 0.0))
    sim.advance(dt, FlangeInputs(**prof(0.0)))  # compiled code loaded
    if trace:
        tracemalloc.start()
    t0 = time.perf_counter()
    t = dt
    while t < duration - 1e-12:
        inp = FlangeInputs(**prof(t))
        t = t + dt
        sim.advance(t, inp)
    wall = time.perf_counter() - t0
    peak = 0.0
    if trace:
        peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
        tracemalloc.stop()
    return wall, sim.state.steps, peak


def through_fmu(fmu, modes, duration, start, prof, dt=1e-3, h=None):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = extract(fmu)
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setInteger([vr["carrier.mode"], vr["sun.mode"]], [1 if m == "speed" else 2 for m in modes])
    f.setReal([vr["init.tau_twist"]], [start.get("tau_start", 0.0)])
    if h is not None:
        f.setReal([vr["solver.h"]], [h])
    names = {"carrier_w": "carrier.w_in", "sun_w": "sun.w_in", "sun_tau": "sun.tau_in",
             "carrier_tau": "carrier.tau_in"}
    p0 = prof(0.0)
    f.setReal([vr[names[k]] for k in p0], list(p0.values()))
    f.exitInitializationMode()
    outs = [vr[o] for o in OUTS]
    f.doStep(0.0, dt)
    t = dt
    t0 = time.perf_counter()
    while t < duration - 1e-12:
        p = prof(t)
        f.setReal([vr[names[k]] for k in p], list(p.values()))
        f.doStep(t, dt)
        t = t + dt
        f.getReal(outs)
    wall = time.perf_counter() - t0
    f.terminate()
    f.freeInstance()
    return wall


def flex_ring(fmu_rigid: str, fmu_flex: str, duration: float, repeat: int) -> dict:
    """The rated case with the flexible ring (configs/wt_2p2MW_stage1_flexring.toml) against
    the rigid reference stage, direct and through the FMU, interleaved (issue 15's target: RTF
    through the FMU with the flexible ring >= half the rigid ring's); and the cost of the rim's
    reduction (a model build, and an FMU initialization with ring.rim_thickness changed)."""
    from fmu_gearbox.model import ring_flex
    name, _, modes, start, prof = cases(RATIO, duration)[1]
    ring_flex._MODES_CACHE.clear()  # the build of the FMU reduced this rim already
    t0 = time.perf_counter()
    m_flex = model_for(modes, config=FLEX_CONFIG)
    build_flex = time.perf_counter() - t0
    t0 = time.perf_counter()
    m_rig = model_for(modes)
    build_rig = time.perf_counter() - t0
    rows = {"rigid": [], "flexible": []}
    for _ in range(repeat):
        for key, m, fmu in (("rigid", m_rig, fmu_rigid), ("flexible", m_flex, fmu_flex)):
            wall, steps, _ = direct(m, duration, start, prof)
            rows[key].append((wall, steps, through_fmu(fmu, modes, duration, start, prof)))
    out = {"case": name, "n_dof": {"rigid": m_rig.n_dof, "flexible": m_flex.n_dof},
           "model_build_s": {"rigid": build_rig, "flexible": build_flex}}
    for key, r in rows.items():
        wd = statistics.median(x[0] for x in r)
        wf = statistics.median(x[2] for x in r)
        out[key] = {"direct_rtf": duration / wd, "us_per_step": wd / r[0][1] * 1e6,
                    "fmu_rtf": duration / wf}
    out["fmu_rtf_ratio"] = out["flexible"]["fmu_rtf"] / out["rigid"]["fmu_rtf"]
    # a changed rim thickness at initialization: a new reduction inside the FMU
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(fmu_flex)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = extract(fmu_flex)
    times = []
    for h_rim in (0.08, 0.07):
        f = FMU2Slave(guid=md.guid, unzipDirectory=d,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="rim")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.setReal([vr["ring.rim_thickness"], vr["carrier.w_in"], vr["sun.tau_in"]],
                  [h_rim, W20, -1.05e6 / RATIO])
        t0 = time.perf_counter()
        f.exitInitializationMode()
        times.append(time.perf_counter() - t0)
        f.terminate()
        f.freeInstance()
    out["fmu_init_s"] = {"built_rim": times[0], "changed_rim_thickness": times[1]}
    return out


def campaign_worker(fmu: str, t_go: float, runs: int, duration: float = 5.0) -> None:
    """One process of campaign_throughput: warm up, wait for the common start time t_go (epoch
    seconds), run the rated 5 s case ``runs`` times through the FMU; prints simulated seconds
    and the wall time of the runs' master loops."""
    name, dur, modes, start, prof = cases(RATIO, duration)[1]
    through_fmu(fmu, modes, 0.02, start, prof)  # imports, compiled code loaded
    time.sleep(max(0.0, t_go - time.time()))
    wall = sum(through_fmu(fmu, modes, dur, start, prof) for _ in range(runs))
    print(runs * dur, wall)


def campaign_throughput(fmu: str, runs: int = 2, duration: float = 5.0,
                        wait: float = 8.0) -> dict:
    """Simulated seconds per wall second with one process per core running the rated case
    through the FMU at the same time: the throughput of a load-case campaign, whose cases are
    independent. Aggregate = sum of simulated time / the slowest process's wall time."""
    n = os.cpu_count() or 1
    t_go = time.time() + wait  # after every process has imported and loaded the kernel
    procs = [subprocess.Popen([sys.executable, __file__, "--campaign-worker", fmu, repr(t_go),
                               str(runs), repr(duration)], stdout=subprocess.PIPE, text=True)
             for _ in range(n)]
    res = [tuple(map(float, p.communicate()[0].split()[-2:])) for p in procs]
    sim = sum(r[0] for r in res)
    wall = max(r[1] for r in res)
    return {"processes": n, "per_process_rtf": [r[0] / r[1] for r in res],
            "aggregate_rtf": sim / wall}


def null_fmu_floor(n_steps=2000, dt=1e-3):
    """Wall time per communication step [s] of the same master loop (setReal 2 inputs, doStep,
    getReal 10 outputs) on an empty pythonfmu slave (benchmarks/null_fmu.py): the part of the
    FMU overhead that pythonfmu's bridge and fmpy's ctypes calls cost whatever the slave does."""
    import tempfile
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from fmu_gearbox.fmu.pythonfmu_patch import build_fmu  # pythonfmu's builder + the exit fix
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_fmu(ROOT / "benchmarks" / "null_fmu.py", dest=tmp)
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="null")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        ins = [vr["u0"], vr["u1"]]
        outs = [vr[f"y{i}"] for i in range(10)]
        t = 0.0
        t0 = time.perf_counter()
        for _ in range(n_steps):
            f.setReal(ins, [1.0, 2.0])
            f.doStep(t, dt)
            t += dt
            f.getReal(outs)
        wall = (time.perf_counter() - t0) / n_steps
        f.terminate()
        f.freeInstance()
    return wall


def instantiate_times(fmu, repeat):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(fmu)
    ts = []
    for i in range(repeat):
        d = extract(fmu)  # masters unpack into a fresh directory each time
        t0 = time.perf_counter()
        f = FMU2Slave(guid=md.guid, unzipDirectory=d,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"i{i}")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        ts.append(time.perf_counter() - t0)
        f.terminate()
        f.freeInstance()
    code = ("import time; t0=time.perf_counter(); from fmpy import extract, read_model_description;"
            "from fmpy.fmi2 import FMU2Slave; md=read_model_description(%r); d=extract(%r);"
            "f=FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,"
            "instanceName='x'); f.instantiate(); f.setupExperiment(startTime=0.0);"
            "f.enterInitializationMode(); f.exitInitializationMode(); print(time.perf_counter()-t0)"
            % (fmu, fmu))
    fresh = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                  check=True).stdout.split()[-1]) for _ in range(repeat)]
    return statistics.median(ts), statistics.median(fresh)


RTOLS = (1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4, 1e-5)


def ivp_comparison(rtols=RTOLS, repeat: int = 5, cycles: float = 3.0):
    """solve_ivp vs ours at matched accuracy on 3 mesh cycles of the rated case. For each
    method's matched tolerance, ``repeat`` back-to-back pairs of one solve_ivp run and five of
    ours (~10 ms each); the speed ratio is the median over the pairs (wall times: medians of
    ``repeat`` runs)."""
    from scipy.integrate import solve_ivp
    from ivp import ModelODE, sample_force
    m = model_for(("speed", "torque"))
    ratio = m.kin.ratio
    inp = FlangeInputs(carrier_w=W20, sun_tau=-1.05e6 / ratio)
    tm = 2 * pi / (m.kin.mesh_teeth * W20)
    t_end = cycles * tm
    t_out = np.linspace(0.0, t_end, 121)
    col = "mesh.sp[1].F_n"
    f_st = abs(inp.sun_tau) / (3 * m.stage.sp.r_b_a)

    def ours(h):
        sim = Simulator(m, h=h)
        sim.initialize(0.0, inp)
        y = [sim.outputs()[sim.names.index(col)]]
        t0 = time.perf_counter()
        for t in t_out[1:]:
            y.append(sim.advance(float(t), inp)[sim.names.index(col)])
        return np.array(y), time.perf_counter() - t0, sim.state.steps

    ref, _, _ = ours(m.config.solver.h / 32)
    mine, wall_mine, steps = ours(m.config.solver.h)
    wall_mine = statistics.median([wall_mine] + [ours(m.config.solver.h)[1]
                                                 for _ in range(repeat - 1)])
    err_mine = np.sqrt(np.mean((mine - ref) ** 2)) / f_st
    res = {"window_s": t_end, "reference": "ours at h/32", "ours": {
        "rms_error": err_mine, "wall_s": wall_mine, "steps": steps}}
    sim = Simulator(m)
    sim.initialize(0.0, inp)
    scale = np.concatenate([np.full(sim.n, 1e-6), np.full(sim.n, 1e-4)])

    def solve(method, rtol):
        ode = ModelODE(sim, inp)
        t0 = time.perf_counter()
        sol = solve_ivp(ode.rhs, (0.0, t_end), ode.y0(), method=method, t_eval=t_out,
                        rtol=rtol, atol=rtol * scale, jac=ode.jac)
        return sol, ode, time.perf_counter() - t0

    for method in ("Radau", "BDF", "LSODA"):
        rows = []
        for rtol in rtols:
            sol, ode, wall = solve(method, rtol)
            if not sol.success:
                rows.append({"rtol": rtol, "ok": False, "wall_s": wall, "msg": sol.message})
                continue
            f = sample_force(sim, sol.y.T, col)
            err = float(np.sqrt(np.mean((f - ref) ** 2)) / f_st)
            rows.append({"rtol": rtol, "ok": True, "wall_s": wall, "rms_error": err,
                         "nfev": ode.nfev})
            if err <= err_mine:
                # pairs of (this method, 5 runs of ours) back to back; the ratio per pair, then
                # the median: a slow phase of the machine then hits both sides of a ratio
                walls, ratios = [wall], []
                for i in range(repeat):
                    if i:
                        walls.append(solve(method, rtol)[2])
                    mine_i = statistics.median(ours(m.config.solver.h)[1] for _ in range(5))
                    ratios.append(walls[-1] / mine_i)
                rows[-1]["wall_s"] = statistics.median(walls)
                rows[-1]["ratio_to_ours"] = statistics.median(ratios)
                break
        matched = [r for r in rows if r.get("ok") and r["rms_error"] <= err_mine]
        res[method] = {"runs": rows, "matched": matched[0] if matched else None}
    return res


REALISTIC_FLEX = ROOT / "configs" / "wt_2p2MW_stage1_realistic_flexring.toml"
REALISTIC_RIGID = ROOT / "configs" / "wt_2p2MW_stage1_realistic.toml"


def realistic_fmu_rtf(pairs: int, duration: float) -> dict:
    """RTF through the FMU of issue 19's realistic model: the realistic config with the flexible
    ring (configs/wt_2p2MW_stage1_realistic_flexring.toml: planet-bearing tilt, tip relief,
    crowning, pin errors, carrier supports, gravity, and the rim of the flexring config), and of
    the realistic config with the rigid ring for comparison; rated 20 rpm / 1.05 MN m, 1 ms
    steps, the two interleaved: median wall over ``pairs`` runs each."""
    from fmu_gearbox.studies.harness import ensure_fmu
    fmus = {k: str(ensure_fmu(c, quiet=True))
            for k, c in (("flexible", REALISTIC_FLEX), ("rigid", REALISTIC_RIGID))}
    name, dur, modes, start, prof = cases(RATIO, duration)[1]
    walls = {k: [] for k in fmus}
    for _ in range(pairs):
        for k, fmu in fmus.items():
            walls[k].append(through_fmu(fmu, modes, dur, start, prof))
    wall = {k: statistics.median(w) for k, w in walls.items()}
    return {"config": REALISTIC_FLEX.name, "duration_s": dur, "fmu_wall_s": wall["flexible"],
            "fmu_rtf": dur / wall["flexible"], "rigid_config": REALISTIC_RIGID.name,
            "rigid_fmu_rtf": dur / wall["rigid"]}


def masters_ratio(fmu: str, runs: int, seconds: float) -> dict:
    """The same FMU in libcosimpy (one instance, no observer) and in an fmpy loop
    (benchmarks/masters.py, fresh processes, medians): simulated s per wall s of each."""
    import masters
    res = {}
    for kind, variant in (("fmpy", "-"), ("libcosim", "none")):
        r = masters.measure(sys.executable, kind, fmu, 1, variant, seconds, runs)
        res[kind] = r if isinstance(r, str) else {"rtf": r["rtf"], "walls": r["walls"]}
    ok = all(isinstance(v, dict) for v in res.values())
    res["fmpy_over_libcosim"] = res["fmpy"]["rtf"] / res["libcosim"]["rtf"] if ok else None
    return res


def dask_campaign(fmu: str, cases_: int, duration: float) -> dict:
    """benchmarks/campaign.py on LocalClusters of 1 and os.cpu_count() workers: simulated s per
    wall s of a load-case sweep through the FMU (harness.simulate, as the sweeps run a case),
    and the scaling between them."""
    from dask.distributed import Client, LocalCluster

    import campaign
    rows = []
    for n in sorted({1, os.cpu_count() or 1}):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            rows.append(campaign.campaign(client, fmu, cases_, duration))
    return {"cases": cases_, "duration_s": duration,
            "rows": [{k: r[k] for k in ("workers", "wall", "rate")} for r in rows],
            "scaling": rows[-1]["rate"] / rows[0]["rate"], "cores": os.cpu_count()}


def accuracy() -> dict:
    """The accuracy targets: the step-convergence criterion of docs/numerics.md at the default
    step (benchmarks/convergence.py: against h/8, RMS <= 0.5 % of the static force, cycle mean
    within 0.1 %, per-cycle peaks within 1 %) and ``python -m fmu_gearbox regress``."""
    import re

    import convergence
    m = convergence.model(True)
    h = m.config.solver.h
    r = convergence.measure(m, h)
    worst = [max(v[i] for v in r.values()) for i in range(3)]
    p = subprocess.run([sys.executable, "-m", "fmu_gearbox", "regress"], cwd=ROOT,
                       capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    mt = re.search(r"(\d+)/(\d+) passed", p.stdout)
    return {"h": h, "rms": worst[0], "mean": worst[1], "peak": worst[2],
            "criterion_met": worst[0] <= 5e-3 and worst[1] <= 1e-3 and worst[2] <= 1e-2,
            "regress": f"{mt.group(1)}/{mt.group(2)}" if mt else f"failed: {p.stdout[-300:]}",
            "regress_met": bool(mt) and mt.group(1) == mt.group(2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: every part once on short cases; numbers not meaningful, "
                         "written only with -o")
    ap.add_argument("-o", "--output", default=None,
                    help="result file (default benchmarks/results.json; none with --quick)")
    ap.add_argument("--also-h", type=float, nargs="*", default=[2e-4],
                    help="extra rows for the rated case at these internal steps (not defaults)")
    ap.add_argument("--campaign-worker", nargs=4, metavar=("FMU", "T_GO", "RUNS", "DUR"),
                    help=argparse.SUPPRESS)
    ap.add_argument("--flex-only", action="store_true",
                    help="only the flexible-ring rows (issue 15) and the realistic config with "
                         "the flexible ring against the rigid one (issue 19), printed, not "
                         "written")
    a = ap.parse_args()
    if a.campaign_worker:
        campaign_worker(a.campaign_worker[0], float(a.campaign_worker[1]),
                        int(a.campaign_worker[2]), float(a.campaign_worker[3]))
        return
    import tempfile

    import build_fmu
    rated, floor_steps, ivp = 5.0, 2000, {"rtols": RTOLS, "repeat": a.repeat}
    if a.output is None and not a.quick:
        a.output = str(ROOT / "benchmarks" / "results.json")
    dist = ROOT / "dist"
    if a.quick:
        a.repeat, a.also_h, rated, floor_steps = 1, [], 0.2, 200
        ivp = {"rtols": (1e-1,), "repeat": 1, "cycles": 0.3}
        dist = Path(tempfile.mkdtemp(prefix="bench_quick_"))
    fmu = str(build_fmu.build(out=dist / "PlanetaryGearbox.fmu"))
    fmu_flex = str(build_fmu.build(config=FLEX_CONFIG,
                                   out=dist / "PlanetaryGearbox_wt_2p2MW_stage1_flexring.fmu"))
    if a.flex_only:
        fr = flex_ring(fmu, fmu_flex, rated, a.repeat)
        fr["realistic"] = realistic_fmu_rtf(a.repeat, 2.0)
        print(json.dumps(fr, indent=1))
        return
    out = {"machine": machine(), "cases": [], "quick": a.quick}
    all_cases = cases(RATIO, rated)
    rows = [(c, None) for c in all_cases] + [(all_cases[1], h) for h in a.also_h]
    floors = []
    for (name, dur, modes, start, prof), h_set in rows:
        m = model_for(modes)
        h = h_set or m.config.solver.h
        d, f = [], []
        # short cases get more pairs, so that every case has >= ~2 s of simulated time per
        # variant: the machine's speed drifts over fractions of a second
        pairs = 1 if a.quick else a.repeat * max(1, round(2.0 / dur))
        for i in range(pairs):  # interleaved, so that slow phases of the machine hit both
            d.append(direct(m, dur, start, prof, h=h_set))
            f.append(through_fmu(fmu, modes, dur, start, prof, h=h_set))
            if i < a.repeat:
                floors.append(null_fmu_floor(floor_steps))
        # memory flat in run length: peak traced memory of a run and of one twice as long
        mem = [direct(m, T, start, prof, trace=True, h=h_set)[2] for T in (dur / 2, dur)]
        wall_d = statistics.median(x[0] for x in d)
        wall_f = statistics.median(f)
        # the overhead from each back-to-back pair, then the median: a drift between pairs
        # cancels, where a ratio of the two medians would keep it
        ovh = statistics.median(fw / dw[0] - 1 for fw, dw in zip(f, d))
        out["cases"].append({
            "case": name, "h": h, "default_h": h_set is None, "duration_s": dur,
            "comm_step_s": 1e-3, "direct_wall_s": wall_d, "direct_rtf": dur / wall_d,
            "steps_per_s": d[0][1] / wall_d, "us_per_step": wall_d / d[0][1] * 1e6,
            "peak_traced_MB": mem[1], "peak_traced_MB_half_length": mem[0],
            "pairs": pairs, "fmu_wall_s": wall_f, "fmu_rtf": dur / wall_f, "fmu_overhead": ovh,
            "fmu_overhead_us_per_comm_step": ovh * wall_d / dur * 1e-3 * 1e6})
    out["null_fmu_us_per_comm_step"] = statistics.median(floors) * 1e6
    tin, tfresh = instantiate_times(fmu, a.repeat)
    out["instantiate_init_s"] = {"in_process": tin, "fresh_process_incl_imports": tfresh}
    out["solve_ivp"] = ivp_comparison(**ivp)
    out["campaign"] = (campaign_throughput(fmu, 1, rated, wait=0.0) if a.quick
                       else campaign_throughput(fmu))
    # issue 19: the realistic config, libcosimpy vs fmpy, a Dask campaign, accuracy
    out["realistic"] = realistic_fmu_rtf(1 if a.quick else a.repeat, 0.2 if a.quick else 2.0)
    out["masters"] = masters_ratio(fmu, 1 if a.quick else 3, 0.2 if a.quick else 1.0)
    out["dask_campaign"] = dask_campaign(fmu, 2 if a.quick else 4, 0.1 if a.quick else 3.0)
    out["accuracy"] = None if a.quick else accuracy()
    out["flex_ring"] = flex_ring(fmu, fmu_flex, rated, a.repeat)


    print(f"machine: {out['machine']['cpu']}, {out['machine']['cores']} cores, "
          f"numba {out['machine']['numba']}")
    print(f"{'case':<32} {'h':>7} {'RTF direct':>10} {'steps/s':>9} {'us/step':>8} "
          f"{'RTF FMU':>8} {'FMU ovh':>8} {'peak MB (T/2, T)':>17}")
    for c in out["cases"]:
        label = c["case"] if c["default_h"] else c["case"].split(",")[0] + ", non-default h"
        print(f"{label:<32} {c['h']:7.0e} {c['direct_rtf']:10.2f} {c['steps_per_s']:9.0f} "
              f"{c['us_per_step']:8.1f} {c['fmu_rtf']:8.2f} {c['fmu_overhead'] * 100:7.1f}% "
              f"{c['peak_traced_MB_half_length']:8.2f} {c['peak_traced_MB']:8.2f}")
    print(f"FMU overhead per 1 ms communication step: "
          + ", ".join(f"{c['fmu_overhead_us_per_comm_step']:.1f} us" for c in out["cases"])
          + f"; an empty pythonfmu slave costs {out['null_fmu_us_per_comm_step']:.1f} us per step "
          f"through the same fmpy calls (the bridge's floor)")
    print(f"instantiate+initialize: {tin:.3f} s in process, {tfresh:.2f} s in a fresh process "
          f"(incl. Python imports)")
    cp = out["campaign"]
    print(f"campaign throughput, rated case through the FMU in {cp['processes']} processes at "
          f"once: {cp['aggregate_rtf']:.1f} simulated s per wall s (per process "
          + ", ".join(f"{r:.1f}" for r in cp["per_process_rtf"]) + ")")
    iv = out["solve_ivp"]
    print(f"solve_ivp on {iv['window_s'] * 1e3:.0f} ms (rated case), reference {iv['reference']}: "
          f"ours rms error {iv['ours']['rms_error']:.2e} of static force in "
          f"{iv['ours']['wall_s']:.3f} s")
    for meth in ("Radau", "BDF", "LSODA"):
        mt = iv[meth]["matched"]
        if mt:
            print(f"  {meth:<6} rtol {mt['rtol']:.0e}: error {mt['rms_error']:.2e}, "
                  f"{mt['wall_s']:.2f} s -> {mt['ratio_to_ours']:.0f}x slower")
        else:
            last = iv[meth]["runs"][-1]
            print(f"  {meth:<6} did not reach our accuracy (best rtol {last['rtol']:.0e}: "
                  f"error {last.get('rms_error', float('nan')):.2e}, {last['wall_s']:.2f} s)")
    re_ = out["realistic"]
    print(f"realistic config with the flexible ring ({re_['config']}), rated, through the FMU: "
          f"RTF {re_['fmu_rtf']:.2f} (rigid ring, {re_['rigid_config']}: "
          f"{re_['rigid_fmu_rtf']:.2f})")
    ms = out["masters"]
    print("libcosimpy vs fmpy, one instance (benchmarks/masters.py): " + ", ".join(
        f"{k} {v['rtf']:.2f}" if isinstance(v, dict) else f"{k} {v}"
        for k, v in ms.items() if k != "fmpy_over_libcosim") + " sim-s per wall-s")
    dc = out["dask_campaign"]
    print(f"Dask campaign ({dc['cases']} cases x {dc['duration_s']:g} s through the FMU): "
          + ", ".join(f"{r['workers']} worker(s) {r['rate']:.2f}" for r in dc["rows"])
          + f" sim-s per wall-s, scaling {dc['scaling']:.2f}")
    ac = out["accuracy"]
    if ac:
        print(f"accuracy at h = {ac['h']:g} s: convergence against h/8 RMS {ac['rms'] * 100:.2f} %,"
              f" mean {ac['mean'] * 100:.3f} %, peak {ac['peak'] * 100:.2f} %; regress "
              f"{ac['regress']} passed")
    fr = out["flex_ring"]
    print(f"flexible ring ({fr['n_dof']['flexible']} coordinates, rated case): direct RTF "
          f"{fr['flexible']['direct_rtf']:.2f} vs rigid {fr['rigid']['direct_rtf']:.2f} "
          f"({fr['flexible']['us_per_step']:.1f} vs {fr['rigid']['us_per_step']:.1f} us/step), "
          f"FMU RTF {fr['flexible']['fmu_rtf']:.2f} vs {fr['rigid']['fmu_rtf']:.2f} (ratio "
          f"{fr['fmu_rtf_ratio']:.2f}); model build {fr['model_build_s']['flexible']:.2f} s vs "
          f"{fr['model_build_s']['rigid']:.2f} s; FMU initialization with a changed rim "
          f"thickness {fr['fmu_init_s']['changed_rim_thickness']:.2f} s")

    targets = issue_targets(out)
    out["targets"] = targets
    t19 = issue19_targets(out)
    out["targets_issue19"] = t19
    if a.output:
        Path(a.output).write_text(json.dumps(out, indent=1, default=str))
    for title, ts in (("issue 19 targets (default step, 1 ms communication step):", t19),
                      ("issue 7 targets (default step, 1 ms communication step):", targets)):
        print(title)
        for t in ts:
            print(f"  {t['target']:<52} {t['goal']:>8}  measured {t['measured']:<14} "
                  f"{'met' if t['met'] else 'NOT met'}")
            if not t["met"] and t.get("why"):
                print(f"    why: {t['why']}")
    print(f"wrote {a.output}" if a.output else "not written (--quick without -o)")
    if a.quick:
        import shutil
        shutil.rmtree(dist, ignore_errors=True)


def issue_targets(out: dict) -> list[dict]:
    """The issue's targets against this run's medians (default-step cases only)."""
    cs = [c for c in out["cases"] if c["default_h"]]
    rtf = min(c["fmu_rtf"] for c in cs)
    ovh = max(c["fmu_overhead"] for c in cs)
    mem = max(c["peak_traced_MB"] / max(c["peak_traced_MB_half_length"], 1e-9) for c in cs)
    iv = out["solve_ivp"]
    ratios = [iv[mt]["matched"]["ratio_to_ours"]
              for mt in ("Radau", "BDF", "LSODA") if iv[mt]["matched"]]
    best = min(ratios) if ratios else float("inf")
    fresh = out["instantiate_init_s"]["fresh_process_incl_imports"]
    # the budget behind the real-time factor: at RTF 20 a 1 ms communication step may take
    # 50 us, of which the FMU overhead (measured) is not available to the internal steps
    slow = min(cs, key=lambda c: c["fmu_rtf"])
    n_sub = round(slow["comm_step_s"] / slow["h"])
    at20_us = slow["comm_step_s"] / 20 * 1e6  # wall time of a communication step at RTF 20
    budget = (at20_us - slow["fmu_overhead_us_per_comm_step"]) / n_sub
    floor = out["null_fmu_us_per_comm_step"]
    comm_us = slow["comm_step_s"] / slow["fmu_rtf"] * 1e6
    return [
        {"target": "real-time factor through the FMU", "goal": ">= 20",
         "measured": f"{rtf:.1f}", "met": rtf >= 20,
         "why": f"RTF 20 leaves {budget:.1f} us per internal step incl. the per-call costs "
                f"({n_sub} steps per 1 ms, after {slow['fmu_overhead_us_per_comm_step']:.1f} us "
                f"of FMU overhead); measured {slow['us_per_step']:.1f} us"},
        {"target": "faster than the best solve_ivp method", "goal": ">= 20x",
         "measured": f"{best:.0f}x", "met": best >= 20,
         "why": f"we would have to be {20 / best:.2f}x faster at equal accuracy"},
        {"target": "FMU overhead", "goal": "<= 10 %", "measured": f"{ovh * 100:.0f} %",
         "met": ovh <= 0.10,
         "why": f"an empty pythonfmu slave alone costs {floor:.1f} us per communication step, "
                f"{floor / comm_us * 100:.0f} % of ours; at RTF 20 it would be "
                f"{floor / at20_us * 100:.0f} %"},
        {"target": "memory flat in run length (peak T / T/2)", "goal": "~1",
         "measured": f"{mem:.2f}", "met": mem <= 1.2},
        {"target": "instantiate + initialize, fresh process", "goal": "<= 1 s",
         "measured": f"{fresh:.2f} s", "met": fresh <= 1.0},
        {"target": "flexible ring: RTF through the FMU / rigid ring's (issue 15)",
         "goal": ">= 0.5", "measured": f"{out['flex_ring']['fmu_rtf_ratio']:.2f}",
         "met": out["flex_ring"]["fmu_rtf_ratio"] >= 0.5,
         "why": f"{out['flex_ring']['flexible']['us_per_step']:.1f} vs "
                f"{out['flex_ring']['rigid']['us_per_step']:.1f} us per internal step"},
    ]


def issue19_targets(out: dict) -> list[dict]:
    """Issue 19's targets against this run (the RTF budget reasoning of issue_targets)."""
    t7 = {t["target"]: t for t in issue_targets(out)}
    cs = [c for c in out["cases"] if c["default_h"]]
    slow = min(cs, key=lambda c: c["fmu_rtf"])
    rtf = slow["fmu_rtf"]
    comm_us = slow["comm_step_s"] / rtf * 1e6
    iv = out["solve_ivp"]
    ratios = [iv[mt]["matched"]["ratio_to_ours"]
              for mt in ("Radau", "BDF", "LSODA") if iv[mt]["matched"]]
    best = min(ratios) if ratios else float("inf")
    re_ = out["realistic"]
    ms = out["masters"]
    ratio = ms.get("fmpy_over_libcosim")
    dc = out["dask_campaign"]
    cores = dc["cores"] or 1
    ac = out.get("accuracy")
    rows = [
        {"target": "RTF through the FMU (fmpy), reference stage", "goal": ">= 20",
         "measured": f"{rtf:.1f}", "met": rtf >= 20,
         "why": f"a 1 ms communication step takes {comm_us:.0f} us against 50 us; "
                + t7["real-time factor through the FMU"]["why"]},
        {"target": "RTF through the FMU, realistic config", "goal": ">= 10",
         "measured": f"{re_['fmu_rtf']:.1f}", "met": re_["fmu_rtf"] >= 10,
         "why": f"{1e3 / re_['fmu_rtf']:.0f} us per 1 ms step against 100 us (config "
                f"{re_['config']}; with the rigid ring RTF {re_['rigid_fmu_rtf']:.1f})"},
        {"target": "libcosimpy within 1.5x of fmpy", "goal": "<= 1.5",
         "measured": "failed" if ratio is None else f"{ratio:.2f}",
         "met": ratio is not None and ratio <= 1.5,
         "why": "libcosimpy's per-step cost beyond the slave's doStep (its worker thread, "
                "benchmarks/thread_state.py) is not ours; see README, Performance"},
        {"target": "faster than the best solve_ivp method", "goal": ">= 30x",
         "measured": f"{best:.0f}x", "met": best >= 30,
         "why": f"we would have to be {30 / best:.2f}x faster at equal accuracy"},
        {"target": f"Dask campaign scaling, {cores} workers vs 1", "goal": f">= {0.8 * cores:.1f}",
         "measured": f"{dc['scaling']:.2f}", "met": dc["scaling"] >= 0.8 * cores,
         "why": "the cores of this VM are not independent (two busy processes run slower "
                "than one); the other engineers' work on the machine counts too"},
    ]
    if ac:
        rows += [
            {"target": "step-convergence criterion at the default h", "goal": "met",
             "measured": f"RMS {ac['rms'] * 100:.2f} %", "met": ac["criterion_met"],
             "why": f"mean {ac['mean'] * 100:.3f} % (<= 0.1 %), peak {ac['peak'] * 100:.2f} % "
                    f"(<= 1 %)"},
            {"target": "regression cases (python -m fmu_gearbox regress)", "goal": "all",
             "measured": ac["regress"], "met": ac["regress_met"]},
        ]
    return rows


if __name__ == "__main__":
    main()
