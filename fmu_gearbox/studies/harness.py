"""Run a scenario through the FMU with fmpy: results, key figures and plots.

    python -m fmu_gearbox run scenarios/X.toml [-o results/X] [--ci]

Builds the FMU with build_fmu.build (or reuses the one in dist/ when its content-hash stamp
matches the package sources, build_fmu.py and the config), samples the scenario's input
profiles on the communication grid, runs ``fmpy.simulate_fmu`` as a standard co-simulation
master (u(t_k) set before doStep(t_k, h); nothing of the future is fed), checks that the run
reached its stop time (a doStep that fails returns fmi2Discard and fmpy silently returns a
truncated result; the FMU's log messages say why), and writes results.parquet / results.csv
(SI, units in units.json and the Parquet metadata), inputs.csv, summary.json, summary.md and
plots/*.png.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ConfigError
from .scenario import INPUTS, INPUT_UNIT, REPO, Scenario, load_scenario, stage_constants
from .summary import balance_summary, jsonable

DEFAULT_CONFIG = REPO / "configs" / "wt_2p2MW_stage1.toml"
DIST = REPO / "dist"
# outputs the summary and the plots need, always recorded
REQUIRED = ("carrier.w", "carrier.tau", "sun.w", "sun.tau", "ring.tau", "carrier.phi",
            "kpi.K_gamma", "power.dissipated")


# ----------------------------------------------------------------------------------------------
# the FMU: build or reuse

def source_digest(config: Path) -> str:
    """SHA-256 over the package sources, build_fmu.py and the config (what goes into an FMU)."""
    from ..fmu import NOT_BUNDLED
    h = hashlib.sha256()
    pkg = REPO / "fmu_gearbox"
    files = sorted(p for p in pkg.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                   and p.relative_to(pkg).parts[0] not in NOT_BUNDLED  # as build_fmu.py
                   and p.suffix not in (".pyc", ".nbi", ".nbc"))
    for p in files + [REPO / "build_fmu.py", Path(config)]:
        h.update(str(p.relative_to(REPO) if p.is_relative_to(REPO) else p.name).encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def default_fmu_path(config: Path) -> Path:
    """dist/PlanetaryGearbox.fmu for the reference config, dist/PlanetaryGearbox_<stem>.fmu
    otherwise (the number of planets is fixed per FMU)."""
    config = Path(config).resolve()
    if config == DEFAULT_CONFIG.resolve():
        return DIST / "PlanetaryGearbox.fmu"
    return DIST / f"PlanetaryGearbox_{config.stem}.fmu"


def ensure_fmu(config: Path = DEFAULT_CONFIG, out: Path | None = None,
               rebuild: bool = False, quiet: bool = False) -> Path:
    """The FMU for ``config``: reused if its stamp (``<fmu>.sha256``) matches the current
    sources, else built (atomically: a temporary file renamed into place)."""
    out = Path(out) if out is not None else default_fmu_path(config)
    stamp = out.with_name(out.name + ".sha256")
    digest = source_digest(config)
    if not rebuild and out.exists() and stamp.exists() and stamp.read_text().strip() == digest:
        return out
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    import build_fmu

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.{os.getpid()}.fmu")
    t0 = time.perf_counter()
    build_fmu.build(Path(config), tmp)
    os.replace(tmp, out)
    stamp.write_text(digest + "\n")
    if not quiet:
        print(f"built {out} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return out


def expected_variables(build_info: dict) -> list[str]:
    """Variable names in value-reference order as the slave registers them with this
    package (GearboxAdapter: parameters, inputs, calculated parameters, outputs, N)."""
    from ..fmu.adapter import GearboxAdapter

    ad = GearboxAdapter(build_info)
    return [v.name for v in list(ad.params) + list(ad.inputs) + list(ad.calculated) +
            list(ad.outputs)] + ["gear.n_planets"]


def check_interface(fmu: Path, md) -> None:
    """The FMU's variables must be this package's variable table, in order: the FMU runs in
    this process and its slave imports the already-imported fmu_gearbox, so an FMU built from
    other sources would get shifted value references (silently wrong inputs)."""
    import zipfile

    from ..fmu.adapter import BUILD_INFO

    with zipfile.ZipFile(fmu) as z:
        info = json.loads(z.read(f"resources/{BUILD_INFO}"))
    expected = expected_variables(info)
    got = [v.name for v in sorted(md.modelVariables, key=lambda v: v.valueReference)]
    if got != expected:
        first = next((i for i, (a, b) in enumerate(zip(got, expected)) if a != b),
                     min(len(got), len(expected)))
        raise ConfigError(f"the FMU's variables differ from this fmu_gearbox package from index "
                          f"{first} ({got[first:first + 1]} vs {expected[first:first + 1]}) "
                          f"(rule: FMU built from the same sources; rebuild it, e.g. "
                          f"python -m fmu_gearbox run ... --rebuild)")


# ----------------------------------------------------------------------------------------------
# inputs and running

def input_table(t: np.ndarray, u: dict[str, np.ndarray]) -> np.ndarray:
    """fmpy input table (structured array): the profile samples u(t_k) on the communication
    grid ``t`` [s], SI.

    The standard co-simulation master: fmpy sets u(t_k) before doStep(t_k, h), and u(0) in
    initialization mode (the initial equilibrium). Nothing of the future is fed: the FMU holds
    or ramps what it was given (``solver.input_hold``; see :func:`applied_inputs`).
    """
    names = list(u)
    arr = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    arr["time"] = t
    for n in names:
        arr[n] = u[n]
    return arr


def applied_inputs(u: dict[str, np.ndarray], k: np.ndarray) -> dict[str, np.ndarray]:
    """The inputs in effect at the output times t_k (grid indices ``k``) under the standard
    master: the value set at t_k-1, u(t_k-1) (u(0) at k = 0). With the linear hold
    (``solver.input_hold = 1``) the FMU ramps u(t_k-2) -> u(t_k-1) over [t_k-1, t_k], so the
    input it sees is the sampled profile delayed by one step and u(t_k-1) is its value at t_k;
    with the zero-order hold (0) u(t_k-1) is the value held over [t_k-1, t_k]. Either way the
    outputs at t_k result from it. ``u``: profile samples on the whole grid."""
    j = np.maximum(np.asarray(k, int) - 1, 0)
    return {n: np.asarray(v)[j] for n, v in u.items()}


def reference_torque(scn: Scenario) -> float:
    """Carrier torque [N m] for the static mesh force: [summary] reference_carrier_torque, else
    the initial operating point (twist, carrier torque, or sun torque x ratio)."""
    if "reference_carrier_torque" in scn.summary:
        return scn.summary["reference_carrier_torque"]
    sv = scn.start_values()
    if scn.modes["carrier"] == 1 and scn.modes["sun"] == 1:
        return abs(float(sv.get("init.tau_twist", 0.0)))
    if scn.modes["carrier"] == 2:
        return abs(float(sv.get("init.carrier_tau", 0.0)))
    return abs(float(sv.get("init.sun_tau", 0.0))) * scn.ratio


@dataclass
class RunResult:
    """One run: outputs and applied inputs on the recorded grid (SI, time index [s])."""

    scenario: Scenario
    df: pd.DataFrame
    inputs: pd.DataFrame
    units: dict[str, str]
    completed: bool
    t_end: float
    messages: list[str] = field(default_factory=list)
    wall_time: float = 0.0
    fmu: Path | None = None
    error: str | None = None

    def info(self) -> dict:
        """Run metadata for summary.json."""
        s = self.scenario
        return {"name": s.name, "description": s.description,
                "scenario": str(s.source) if s.source else None, "config": str(s.config),
                "ci": s.ci, "modes": s.modes, "duration": s.duration, "step": s.step,
                "t_end": self.t_end, "completed": self.completed, "error": self.error,
                "messages": self.messages, "wall_time": self.wall_time,
                "fmu": str(self.fmu) if self.fmu else None,
                "start_values": s.start_values()}


class IncompleteRun(RuntimeError):
    """The FMU stopped before the stop time (``result`` holds what was recorded)."""

    def __init__(self, result: RunResult):
        self.result = result
        why = result.error or "; ".join(result.messages) or "no FMU message"
        super().__init__(f"{result.scenario.name}: run stopped at t = {result.t_end:.6g} s of "
                         f"{result.scenario.duration:.6g} s: {why}")


_PRINT_LOGGER = []  # fmpy's default logger as a C callback, alive for the whole process


def restore_fmpy_logger() -> None:
    """Point fmpy's native logger proxy back at fmpy's default logger (printLogMessage).

    The proxy (fmpy/logging, ``addLoggerProxy``) has ONE process-wide target: simulate_fmu
    with ``logger=`` points it at that callback, whose C thunk is freed when simulate_fmu's
    callbacks go out of scope. Every FMU instantiated later with fmpy's default callbacks then
    calls the freed thunk at its first log message and the process crashes (seen: a later
    FMU2Slave's doStep with a bad input segfaulted)."""
    from ctypes import byref

    from fmpy.fmi1 import printLogMessage
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    if not _PRINT_LOGGER:
        _PRINT_LOGGER.append(fmi2CallbackLoggerTYPE(printLogMessage))
    cb = fmi2CallbackFunctions()  # a fresh struct: the proxy only takes a non-proxy logger
    cb.logger = _PRINT_LOGGER[0]
    addLoggerProxy(byref(cb))


def simulate(scn: Scenario, fmu: Path | None = None, progress: bool | None = None,
             extra_start_values: dict | None = None) -> RunResult:
    """Run ``scn`` through the FMU with fmpy.simulate_fmu; never raises for a failed run
    (``completed`` False, FMU messages collected). ``extra_start_values`` override parameters
    (SI), e.g. for sensitivity or regression-detection checks.

    The FMU is loaded once per process (:mod:`fmu_gearbox.studies.loaded_fmu`: model
    description read and checked once, extracted once, an instance reused through fmi2Reset,
    which constructs a new slave object), so a sweep's worker pays the fixed cost of a fresh
    simulate_fmu once; the results are those of a fresh instance (tests/test_loaded_fmu.py).
    Raises ConfigError if the FMU's variables are not this package's (check_interface)."""
    from fmpy import simulate_fmu
    from tqdm import tqdm

    from . import loaded_fmu

    fmu = Path(fmu) if fmu is not None else ensure_fmu(scn.config)
    lf = loaded_fmu.load(fmu, check_interface)
    sv = scn.start_values()
    sv.update(extra_start_values or {})
    t = scn.times()
    u = scn.input_values(t)
    names = lf.outputs
    chosen = names if scn.outputs is None else [n for n in names if n in scn.outputs or
                                                n in REQUIRED or ".F_n" in n or
                                                n.startswith(("bearing.", "ring."))]
    messages: list[str] = []

    def logger(status, msg):
        if status >= 1:  # warning and worse
            messages.append(msg.decode(errors="replace") if isinstance(msg, bytes) else str(msg))

    n = len(t) - 1
    if progress is None:  # automatic: long runs on a terminal only
        progress = n >= 2000 and sys.stderr.isatty()
    bar = tqdm(total=n, desc=scn.name, unit="step", disable=not progress, leave=False)
    done = [0]

    def step_finished(time_, _rec):
        k = int(round(time_ / scn.step))
        if k > done[0]:
            bar.update(k - done[0])
            done[0] = k
        return True

    t0 = time.perf_counter()
    error, res, inst = None, None, None
    try:
        with loaded_fmu.log_to(logger):
            inst = loaded_fmu.take(lf)
            res = simulate_fmu(lf.unzipdir, start_time=0.0, stop_time=scn.duration,
                               output_interval=scn.step, start_values=sv,
                               input=input_table(t, u), output=chosen,
                               step_finished=step_finished, model_description=lf.md,
                               fmu_instance=inst)
    except Exception as e:  # noqa: BLE001 - report any master-side failure with the log
        error = f"{type(e).__name__}: {e}"
    finally:
        if inst is not None:  # also after a failure: the next run resets it
            loaded_fmu.give_back(lf, inst)
        bar.close()
        restore_fmpy_logger()
    wall = time.perf_counter() - t0
    if res is None or len(res) == 0:
        df = pd.DataFrame(columns=chosen, index=pd.Index([], name="time"), dtype=float)
    else:
        df = pd.DataFrame({c: res[c] for c in chosen}, index=pd.Index(res["time"], name="time"))
        df = df[~df.index.duplicated(keep="last")]
    t_end = float(df.index[-1]) if len(df) else 0.0
    completed = error is None and math.isclose(t_end, scn.duration, rel_tol=1e-9, abs_tol=1e-12)
    uk = applied_inputs(u, np.rint(df.index.to_numpy() / scn.step).astype(int))
    inp = pd.DataFrame({k: uk[k] for k in INPUTS}, index=df.index)
    units = {c: lf.units.get(c, "1") for c in chosen} | {k: INPUT_UNIT[k] for k in INPUTS}
    return RunResult(scn, df, inp, units, completed, t_end, messages, wall, fmu, error)


def run(scn: Scenario, fmu: Path | None = None, progress: bool | None = None,
        extra_start_values: dict | None = None) -> RunResult:
    """Like :func:`simulate` but raises :class:`IncompleteRun` if the stop time was not
    reached."""
    r = simulate(scn, fmu, progress, extra_start_values)
    if not r.completed:
        raise IncompleteRun(r)
    return r


# ----------------------------------------------------------------------------------------------
# results

def summarize_run(r: RunResult) -> dict:
    """Key figures (fmu_gearbox.studies.summary) of a run; empty if nothing was recorded."""
    from .summary import summarize

    if len(r.df) < 2:
        return {}
    s = r.scenario
    c = stage_constants(s.config, s.parameters)
    used = {k: r.inputs[k].to_numpy() for k in s.used_inputs}
    out = summarize(r.df, used, n_planets=c.n_planets, ratio=c.ratio, z_ring=c.z_ring,
                    r_b_sun=c.r_b_sun, beta_b=c.beta_b, reference_torque=reference_torque(s),
                    min_cycles=s.summary.get("steady_min_cycles", 3.0),
                    from_equilibrium=s.parameters.get("init.state", 0) == 0)
    from ..analysis.damping import modes_below
    model = scenario_model(s)
    out["modal_damping"] = modes_below(model, 200.0)
    if all(f"{b}.{c}" in r.df.columns for b in ("bearing.s", "bearing.c", "ring")
           for c in ("F_x", "F_y", "F_a", "M_x", "M_y")):
        out["balance"] = balance_summary(run_balance(r, model))
    return out


def run_balance(r: RunResult, model) -> pd.DataFrame:
    """Stage balance time series (summary.stage_balance) of a run."""
    from .summary import stage_balance
    weight = float(model.b_m.sum()) * np.asarray(model.gravity, float)
    loads = {k: r.inputs[k].to_numpy() for k in r.inputs.columns if k.startswith("carrier.")}
    return stage_balance(r.df, loads, model.config.loads.axial_position, weight)


def scenario_model(s: Scenario):
    """The lumped model of the scenario's stage: its config with the scenario's parameters
    and flange modes (the FMU's parameter mapping)."""
    from ..fmu.adapter import model_for
    from .scenario import fmu_adapter_for

    ad = fmu_adapter_for(s.config)
    par = dict(s.parameters) | {f"{k}.mode": v for k, v in s.modes.items()}
    for k, v in par.items():
        if k in ad.par:
            ad.set_value(k, v)
    # the FMU built this model at initialization in this process: model_for gives a copy
    return model_for(ad.config_raw(), str(s.config))


def write_results(r: RunResult, outdir: Path, plots: bool = True) -> dict:
    """Write tables, units, summary (JSON, Markdown) and plots to ``outdir``; returns the
    summary dict."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from . import plots as P
    from .summary import to_markdown

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    units = {"time": "s"} | r.units
    (outdir / "units.json").write_text(json.dumps(units, indent=1) + "\n")
    table = pa.Table.from_pandas(r.df.reset_index(), preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"fmu_gearbox.units"] = json.dumps(units).encode()
    pq.write_table(table.replace_schema_metadata(meta), outdir / "results.parquet")
    write_csv(r.df, outdir / "results.csv")
    write_csv(r.inputs, outdir / "inputs.csv")
    summary = summarize_run(r)
    if summary.get("balance"):
        run_balance(r, scenario_model(r.scenario)).to_csv(outdir / "balance.csv",
                                                          float_format="%.9g")
    if summary:  # design checks (issue 17): stresses, rating view, damage, bearing lives
        from .design_checks import for_run
        design = for_run(r.df, r.scenario.config)
        if design:
            summary["design"] = design
    info = r.info()
    doc = jsonable({"run": info, "summary": summary, "units": {
        "force": "N", "torque": "N.m", "speed": "rad/s", "time": "s", "power": "W"}})
    (outdir / "summary.json").write_text(json.dumps(doc, indent=1) + "\n")
    if summary:
        from .design_checks import markdown as design_md
        (outdir / "summary.md").write_text(to_markdown(info, summary)
                                           + design_md(summary.get("design", {})))
    if plots and len(r.df) > 8:
        s = r.scenario
        files = P.all_plots(r.df, outdir / "plots", n_planets=s.n_planets, z_ring=s.z_ring,
                            name=s.name, spectrum_of=s.plots.get("spectrum", "mesh.sp[1].F_n"),
                            spectrum_window=s.plots.get("spectrum_window"),
                            angle_window=s.plots.get("angle_window"),
                            zoom_window=s.plots.get("zoom_window"),
                            torque_inputs=r.inputs if 2 in s.modes.values() else None)
        if "stresses" in summary.get("design", {}):
            from .design_checks import stress_plot
            files = [*files, stress_plot(r.df, s.n_planets, outdir / "plots" / "stresses.png",
                                         f"{s.name}: tooth stresses")]
        doc["plots"] = [str(f) for f in files]
    return doc


def write_csv(df: pd.DataFrame, path: Path) -> None:
    """A time-indexed table as CSV, 9 significant digits: the values pandas' to_csv with
    float_format="%.9g" writes, ~4x faster (startup's results.csv, 25001 x 93: 2.5 s instead of
    10.7 s on the loaded development machine)."""
    data = np.column_stack([df.index.to_numpy(float), df.to_numpy(float)])
    header = ",".join([df.index.name or "time"] + [str(c) for c in df.columns])
    np.savetxt(path, data, fmt="%.9g", delimiter=",", header=header, comments="")


def load_results(outdir: Path) -> tuple[pd.DataFrame, dict]:
    """Read results.parquet and units back (time index [s])."""
    import pyarrow.parquet as pq

    t = pq.read_table(Path(outdir) / "results.parquet")
    units = json.loads(t.schema.metadata[b"fmu_gearbox.units"])
    return t.to_pandas().set_index("time"), units


# ----------------------------------------------------------------------------------------------
# command line

def add_arguments(p) -> None:
    """Arguments of the ``run`` command."""
    p.add_argument("scenario", help="scenario TOML (scenarios/*.toml)")
    p.add_argument("-o", "--output", help="result folder (default results/<name>)")
    p.add_argument("--ci", action="store_true", help="run the short CI variant ([ci] table)")
    p.add_argument("--fmu", help="use this FMU instead of building/reusing dist/*.fmu")
    p.add_argument("--rebuild", action="store_true", help="rebuild the FMU even if up to date")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar (default: for runs over 2000 steps on a terminal)")


def main(a) -> int:
    """``run`` command: 0 if the run completed, 1 if it stopped early (results written)."""
    t0 = time.perf_counter()
    scn = load_scenario(a.scenario, ci=a.ci)
    fmu = Path(a.fmu) if a.fmu else ensure_fmu(scn.config, rebuild=a.rebuild)
    r = simulate(scn, fmu, progress=a.progress)
    out = Path(a.output) if a.output else Path("results") / scn.name
    doc = write_results(r, out, plots=not a.no_plots)
    w = doc.get("summary", {}).get("worst", {})
    print(f"{scn.name}: {'completed' if r.completed else 'STOPPED EARLY'} "
          f"t = {r.t_end:.6g}/{scn.duration:.6g} s, simulate {r.wall_time:.1f} s, total "
          f"{time.perf_counter() - t0:.1f} s -> {out}/")
    if w:
        print(f"  dynamic factor {w['dynamic_factor']:.3f}, separations {w['separations']}, "
              f"back-flank contacts {w['back_flank_contacts']}, impact peak "
              f"{w['impact_peak'] / 1e3:.1f} kN")
    if not r.completed:
        why = r.error or "; ".join(r.messages) or "no FMU message"
        print(f"error: the FMU stopped at t = {r.t_end:.6g} s: {why}", file=sys.stderr)
        return 1
    return 0
