#!/usr/bin/env python3
"""Campaign throughput on Dask (issue 19): simulated seconds per wall second of a small sweep of
load cases through the FMU, for 1 and 2 workers (or a running cluster).

    python benchmarks/campaign.py [--workers 1 2] [--cases 4] [--duration 1.0]
                                  [--path harness|fresh] [--scheduler tcp://HOST:8786]
                                  [--fmu dist/PlanetaryGearbox.fmu]

Each case is the reference stage at 20 rpm (carrier speed-driven) with a sun torque for a
carrier torque from 0.3 to 1.05 MN m, from quasi-static equilibrium, 1 ms communication steps,
every output recorded each step, run the way the sweeps run a case:

* ``--path harness`` (default): ``harness.simulate``, i.e. fmpy.simulate_fmu on the FMU loaded
  once per worker process (fmu_gearbox.studies.loaded_fmu: model description and extraction
  once, the instance reused through fmi2Reset);
* ``--path fresh``: fmpy.simulate_fmu on the .fmu file, a fresh extraction and instance per
  case (what the harness did before the reuse).

Per worker count a LocalCluster (one process per worker, one thread each) is started and every
worker is warmed up with ``client.run`` (one short case in each worker process: imports, the
compiled kernel, the FMU loaded), then the cases are submitted at once; the wall time runs from
submission to the last result, so it includes each case's instantiation (or reset) and
initialization. Throughput = cases x duration / wall; the scaling is the throughput with n
workers over the throughput with one. With --scheduler the cases run on that cluster's workers
instead (one measurement; the workers need the FMU at the same path, see docs/sweeps.md
"Running on a cluster"). Prints; asserts nothing.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RATIO = 1 + 89 / 19  # carrier torque / sun torque of the reference stage (ring fixed)


def scenario(torque: float, duration: float):
    """The load case: 20 rpm, carrier torque ``torque`` [N m] reacted by the sun."""
    from fmu_gearbox.studies.scenario import parse_scenario

    return parse_scenario({
        "scenario": {"name": f"campaign_{torque:.0f}", "duration": duration, "step": 1e-3},
        "flanges": {"carrier": "speed", "sun": "torque"},
        "inputs": {"carrier.w_in": {"shape": "constant", "unit": "rpm", "value": 20.0},
                   "sun.tau_in": {"shape": "constant", "value": -torque / RATIO}}})


def run_case(fmu: str, torque: float, duration: float, path: str = "harness") -> dict:
    """One load case through the FMU in this process: wall [s] and the last sun speed."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from fmu_gearbox.studies import harness

    scn = scenario(torque, duration)
    t0 = time.perf_counter()
    if path == "harness":
        r = harness.simulate(scn, Path(fmu), progress=False)
        ok, last = r.completed, float(r.df["sun.w"].iloc[-1])
    else:
        from fmpy import simulate_fmu
        t = scn.times()
        try:
            res = simulate_fmu(fmu, start_time=0.0, stop_time=duration, output_interval=scn.step,
                               start_values=scn.start_values(),
                               input=harness.input_table(t, scn.input_values(t)),
                               debug_logging=True, logger=lambda *a: None)
        finally:
            harness.restore_fmpy_logger()
        ok, last = abs(res["time"][-1] - duration) < 1e-9, float(res["sun.w"][-1])
    return {"wall": time.perf_counter() - t0, "pid": os.getpid(), "ok": ok, "last": last}


def campaign(client, fmu: str, cases: int, duration: float, path: str = "harness") -> dict:
    """Run the cases on client's workers: wall [s] and simulated s per wall s."""
    n_workers = len(client.scheduler_info()["workers"])
    client.run(run_case, fmu, 1e6, 0.02, path)  # in every worker process, once
    torques = [3e5 + (1.05e6 - 3e5) * i / max(1, cases - 1) for i in range(cases)]
    t0 = time.perf_counter()
    res = client.gather([client.submit(run_case, fmu, tq, duration, path, pure=False)
                         for tq in torques])
    wall = time.perf_counter() - t0
    if not all(r["ok"] for r in res):
        raise SystemExit(f"a case stopped early: {res}")
    return {"workers": n_workers, "wall": wall, "rate": cases * duration / wall,
            "case_walls": [round(r["wall"], 2) for r in res],
            "pids": len({r["pid"] for r in res})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--cases", type=int, default=4)
    ap.add_argument("--duration", type=float, default=1.0, help="simulated s per case")
    ap.add_argument("--path", choices=("harness", "fresh"), default="harness",
                    help="harness.simulate (FMU loaded once per worker) or a fresh "
                         "simulate_fmu per case")
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--fmu", default=None)
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    if a.fmu is None:
        from fmu_gearbox.studies.harness import ensure_fmu
        a.fmu = str(ensure_fmu(quiet=True))
    fmu = str(Path(a.fmu).resolve())
    from dask.distributed import Client, LocalCluster
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}; {a.cases} cases x "
          f"{a.duration:g} s simulated, 1 ms steps, path {a.path}; FMU {fmu}")
    rows = []
    if a.scheduler:
        with Client(a.scheduler) as client:
            rows.append(campaign(client, fmu, a.cases, a.duration, a.path))
    else:
        for n in a.workers:
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster, Client(cluster) as client:
                rows.append(campaign(client, fmu, a.cases, a.duration, a.path))
    one = next((r["rate"] for r in rows if r["workers"] == 1), None)
    for r in rows:
        scaling = "" if one is None else (f"; {r['rate'] / one:.2f} x one worker's, target >= "
                                          f"{0.8 * r['workers']:.1f}")
        print(f"  {r['workers']} worker(s): {r['rate']:.2f} simulated s per wall s (wall "
              f"{r['wall']:.1f} s, cases {r['case_walls']} s, {r['pids']} processes){scaling}")
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
