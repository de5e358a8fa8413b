"""Load cases as data: the scenario TOML schema, its validation and the input profiles.

A scenario names a gear-set config, the flange modes, FMU parameter overrides (start values),
one input profile per input the modes use, the duration and communication step, the outputs to
record and a short CI variant. The schema is documented in docs/scenarios.md. This module is an
edge: units (rpm, kN.m, ms, deg, ...) are converted to SI here and nowhere else; every error
names the field, the value and the rule; unknown keys are errors.

Recorded files (OpenFAST .out/.outb, CSV, Parquet) feed inputs through ``[inputs.replay]``
(``parse_replay``; the readers and the main-bearing transfer are in ``replay.py``).

Profiles are small frozen dataclasses with ``values(t) -> ndarray`` (SI, vectorised over the
time grid); the harness samples them on the communication grid.
"""
from __future__ import annotations

import copy
import csv
import functools
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..units import DEG, MM, RPM
from .replay import (FILE_UNITS_EXTRA, HEADER, Recording, RecordingError, read_recording,
                     shaft_to_gearbox)

REPO = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = "configs/wt_2p2MW_stage1.toml"

# the main shaft's non-torque loads on the carrier: optional profiles, 0 if not given
LOAD_INPUTS = ("carrier.F_x_in", "carrier.F_y_in", "carrier.F_z_in", "carrier.M_x_in",
               "carrier.M_y_in")
INPUTS = ("carrier.w_in", "carrier.tau_in", "sun.w_in", "sun.tau_in") + LOAD_INPUTS
FLANGES = ("carrier", "sun")
MODE_CODES = {"speed": 1, "torque": 2}
MODE_NAMES = {v: k for k, v in MODE_CODES.items()}
# the input each (flange, mode) reads, and the init.* parameter that starts it
MODE_INPUT = {("carrier", 1): "carrier.w_in", ("carrier", 2): "carrier.tau_in",
              ("sun", 1): "sun.w_in", ("sun", 2): "sun.tau_in"}
INIT_PARAM = {"carrier.w_in": "init.carrier_w", "carrier.tau_in": "init.carrier_tau",
              "sun.w_in": "init.sun_w", "sun.tau_in": "init.sun_tau"}
INPUT_UNIT = {"carrier.w_in": "rad/s", "carrier.tau_in": "N.m", "sun.w_in": "rad/s",
              "sun.tau_in": "N.m", "carrier.F_x_in": "N", "carrier.F_y_in": "N",
              "carrier.F_z_in": "N", "carrier.M_x_in": "N.m", "carrier.M_y_in": "N.m"}

# edge unit -> (SI unit, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "1": ("1", 1.0), "s": ("s", 1.0), "ms": ("s", 1e-3), "min": ("s", 60.0),
    "rad/s": ("rad/s", 1.0), "rpm": ("rad/s", RPM), "1/min": ("rad/s", RPM),
    "N.m": ("N.m", 1.0), "Nm": ("N.m", 1.0), "kN.m": ("N.m", 1e3), "kNm": ("N.m", 1e3),
    "MN.m": ("N.m", 1e6), "MNm": ("N.m", 1e6),
    "rad": ("rad", 1.0), "deg": ("rad", DEG), "m": ("m", 1.0), "mm": ("m", MM),
    "um": ("m", 1e-6),
    "kg": ("kg", 1.0), "kg.m2": ("kg.m2", 1.0), "N": ("N", 1.0), "kN": ("N", 1e3),
    "N/m": ("N/m", 1.0), "N.m/rad": ("N.m/rad", 1.0), "N.m.s/rad": ("N.m.s/rad", 1.0),
    "Pa": ("Pa", 1.0), "kg/m3": ("kg/m3", 1.0), "m/s2": ("m/s2", 1.0), "W": ("W", 1.0),
}

# unit spellings of recorded files (OpenFAST's unit row: kN-m, deg/s, ...) -> SI
FILE_UNITS: dict[str, tuple[str, float]] = dict(UNITS, **FILE_UNITS_EXTRA)

_TOP_KEYS = {"scenario", "flanges", "initial", "parameters", "inputs", "summary", "plots", "ci"}
_SCENARIO_KEYS = {"name", "description", "config", "duration", "step", "outputs"}
_CI_KEYS = {"description", "duration", "step", "parameters", "inputs", "summary", "plots"}
_SUMMARY_KEYS = {"reference_carrier_torque", "steady_min_cycles"}
_PLOT_KEYS = {"spectrum", "spectrum_window", "angle_window", "zoom_window"}
# [initial] state -> FMU parameter init.state (fmu/interface.py INIT_STATES)
INITIAL_STATES = {"equilibrium": 0, "rest": 1}


class ScenarioError(ConfigError):
    """A scenario file breaks the schema (message: where, field, value, rule)."""


# ----------------------------------------------------------------------------------------------
# profiles (SI values, vectorised over t [s])

def _transition(u: np.ndarray, kind: str) -> np.ndarray:
    """Normalised transition 0 -> 1 for u in [0, 1]; 'cycloidal' has zero slope at both ends
    (continuous acceleration: a speed kink would kick the drivetrain's torsional modes)."""
    u = np.clip(u, 0.0, 1.0)
    if kind == "cycloidal":
        return u - np.sin(2.0 * np.pi * u) / (2.0 * np.pi)
    return u


@dataclass(frozen=True)
class Constant:
    """u(t) = value."""

    value: float

    def values(self, t: np.ndarray) -> np.ndarray:
        """Profile on the time grid t [s] (SI)."""
        return np.full(np.shape(t), self.value, dtype=float)


@dataclass(frozen=True)
class Ramp:
    """initial until ``start``, transition to ``final`` over ``duration`` [s], then final."""

    initial: float
    final: float
    start: float
    duration: float
    transition: str = "linear"

    def values(self, t: np.ndarray) -> np.ndarray:
        """Profile on the time grid t [s] (SI)."""
        t = np.asarray(t, float)
        if self.duration == 0.0:
            return np.where(t < self.start, self.initial, self.final).astype(float)
        u = _transition((t - self.start) / self.duration, self.transition)
        return self.initial + (self.final - self.initial) * u


@dataclass(frozen=True)
class Step:
    """initial before ``time`` [s], final from it on."""

    initial: float
    final: float
    time: float

    def values(self, t: np.ndarray) -> np.ndarray:
        """Profile on the time grid t [s] (SI)."""
        return np.where(np.asarray(t) < self.time, self.initial, self.final).astype(float)


@dataclass(frozen=True)
class Trapezoid:
    """base -> peak over ``rise``, ``hold`` at peak, -> final over ``fall``, from ``start``."""

    peak: float
    rise: float
    hold: float
    fall: float
    start: float = 0.0
    base: float = 0.0
    final: float = 0.0
    transition: str = "linear"

    def values(self, t: np.ndarray) -> np.ndarray:
        """Profile on the time grid t [s] (SI)."""
        t = np.asarray(t, float)
        up = Ramp(self.base, self.peak, self.start, self.rise, self.transition).values(t)
        t_fall = self.start + self.rise + self.hold
        down = Ramp(self.peak, self.final, t_fall, self.fall, self.transition).values(t)
        return np.where(t < t_fall, up, down)


@dataclass(frozen=True)
class Points:
    """Piecewise-linear through (time, value) points; end values held outside. A repeated
    time is a jump. Also the form CSV series take after unit conversion."""

    time: tuple[float, ...]
    value: tuple[float, ...]
    interpolation: str = "linear"  # linear | previous (zero-order hold of the samples)

    def values(self, t: np.ndarray) -> np.ndarray:
        """Profile on the time grid t [s] (SI)."""
        tp, vp = np.asarray(self.time), np.asarray(self.value)
        if self.interpolation == "previous":
            i = np.clip(np.searchsorted(tp, t, side="right") - 1, 0, len(tp) - 1)
            return vp[i].astype(float)
        return np.interp(t, tp, vp)


@dataclass(frozen=True)
class Series(Points):
    """A recorded time series (CSV file) after unit conversion; must cover the run."""


@dataclass(frozen=True)
class Rigid:
    """Rigid-body kinematics: factor x another input (sun.w_in = (1 + z_r/z_s) carrier.w_in,
    exactly, for speed/speed runs)."""

    source: str
    factor: float
    profile: Any

    def values(self, t: np.ndarray) -> np.ndarray:
        """Profile on the time grid t [s] (SI)."""
        return self.factor * self.profile.values(t)


# ----------------------------------------------------------------------------------------------
# the scenario

@dataclass(frozen=True)
class Scenario:
    """A validated load case (SI). ``parameters`` are FMU start values other than the modes
    and the ``init.*`` values the harness derives from the profiles at t = 0."""

    name: str
    description: str
    source: Path | None
    config: Path
    modes: dict[str, int]
    parameters: dict[str, Any]
    inputs: dict[str, Any]  # used input -> profile
    duration: float
    step: float
    outputs: tuple[str, ...] | None  # None: all outputs
    n_planets: int
    ratio: float
    z_ring: float
    summary: dict[str, Any] = field(default_factory=dict)
    plots: dict[str, Any] = field(default_factory=dict)
    ci: bool = False

    @property
    def used_inputs(self) -> tuple[str, ...]:
        """Inputs the flange modes read (carrier first)."""
        return tuple(MODE_INPUT[(f, self.modes[f])] for f in FLANGES)

    def times(self) -> np.ndarray:
        """Communication grid [s] (the same float arithmetic as fmpy: k * step)."""
        n = int(round(self.duration / self.step))
        return np.arange(n + 1) * self.step

    def input_values(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """All four inputs on t [s] (SI): profiles for the used ones, the constant initial
        value (init.*) for the others, so the FMU sees consistent values everywhere."""
        sv = self.start_values()
        out = {}
        for name in INPUTS:
            if name in self.inputs:
                out[name] = self.inputs[name].values(t)
            else:
                out[name] = np.full(np.shape(t), float(sv.get(INIT_PARAM.get(name), 0.0)))
        return out

    def start_values(self) -> dict[str, Any]:
        """FMU start values: parameters, modes and init.* of the used inputs at t = 0."""
        sv = dict(self.parameters)
        sv["carrier.mode"] = self.modes["carrier"]
        sv["sun.mode"] = self.modes["sun"]
        for name, prof in self.inputs.items():
            if name in INIT_PARAM:  # (the carrier loads have no init.* parameter)
                sv[INIT_PARAM[name]] = float(prof.values(np.array([0.0]))[0])
        return sv


# ----------------------------------------------------------------------------------------------
# loading and validation

def _err(where: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{where}: {msg}")


def _num(d: dict, key: str, where: str, default: Any = ..., *, positive: bool = False,
         nonneg: bool = False) -> float:
    if key not in d:
        if default is ...:
            raise _err(where, f"{key} is missing (rule: required number)")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(where, f"{key} = {v!r} (rule: finite number)")
    if positive and not v > 0:
        raise _err(where, f"{key} = {v!r} (rule: positive number)")
    if nonneg and v < 0:
        raise _err(where, f"{key} = {v!r} (rule: non-negative number)")
    return float(v)


def _unknown(d: dict, allowed: set, where: str) -> None:
    extra = sorted(set(d) - allowed)
    if extra:
        raise _err(where, f"unknown key(s) {extra} (rule: one of {sorted(allowed)})")


def _table(d: dict, key: str, where: str) -> dict:
    v = d.get(key, {})
    if not isinstance(v, dict):
        raise _err(where, f"{key} = {v!r} (rule: a table)")
    return v


def unit_factor(unit: str, si_unit: str, where: str) -> float:
    """Factor from ``unit`` to ``si_unit``; error if unknown or of another quantity."""
    if unit not in UNITS:
        raise _err(where, f"unit = {unit!r} (rule: one of {sorted(UNITS)})")
    si, fac = UNITS[unit]
    if si != si_unit:
        raise _err(where, f"unit = {unit!r} is {si}, not {si_unit} (rule: unit of the "
                          f"variable's quantity)")
    return fac


_PROFILE_KEYS = {
    "constant": {"value"},
    "ramp": {"initial", "final", "start", "duration", "transition"},
    "step": {"initial", "final", "time"},
    "trapezoid": {"peak", "rise", "hold", "fall", "start", "base", "final", "transition"},
    "points": {"time", "value", "interpolation"},
    "csv": {"file", "column", "time_column", "interpolation"},
    "rigid": {"source"},
}


def _transition_kind(d: dict, where: str) -> str:
    kind = d.get("transition", "linear")
    if kind not in ("linear", "cycloidal"):
        raise _err(where, f"transition = {kind!r} (rule: 'linear' or 'cycloidal')")
    return kind


def _interp_kind(d: dict, where: str) -> str:
    kind = d.get("interpolation", "linear")
    if kind not in ("linear", "previous"):
        raise _err(where, f"interpolation = {kind!r} (rule: 'linear' or 'previous')")
    return kind


def _check_time(t: np.ndarray, where: str, what: str) -> None:
    if not np.all(np.isfinite(t)):
        raise _err(where, f"{what} contains a non-finite time (rule: finite)")
    bad = np.flatnonzero(np.diff(t) < 0)
    if bad.size:
        i = int(bad[0])
        raise _err(where, f"{what} is not monotonic: t[{i + 1}] = {t[i + 1]!r} < t[{i}] = "
                          f"{t[i]!r} (rule: non-decreasing time)")


def parse_profile(name: str, d: dict, where: str, base_dir: Path):
    """One input profile table -> a profile object (SI). ``rigid`` is resolved later."""
    if not isinstance(d, dict):
        raise _err(where, f"{d!r} (rule: a table with a 'shape' key)")
    shape = d.get("shape")
    if shape not in _PROFILE_KEYS:
        raise _err(where, f"shape = {shape!r} (rule: one of {sorted(_PROFILE_KEYS)})")
    allowed = _PROFILE_KEYS[shape] | {"shape"} | ({"unit"} if shape not in ("csv", "rigid")
                                                   else set())
    _unknown(d, allowed, where)
    si_unit = INPUT_UNIT[name]
    fac = unit_factor(d["unit"], si_unit, where) if "unit" in d else 1.0
    if shape == "constant":
        return Constant(fac * _num(d, "value", where))
    if shape == "ramp":
        return Ramp(fac * _num(d, "initial", where), fac * _num(d, "final", where),
                    _num(d, "start", where, 0.0, nonneg=True),
                    _num(d, "duration", where, nonneg=True), _transition_kind(d, where))
    if shape == "step":
        return Step(fac * _num(d, "initial", where), fac * _num(d, "final", where),
                    _num(d, "time", where, nonneg=True))
    if shape == "trapezoid":
        base = _num(d, "base", where, 0.0)
        return Trapezoid(fac * _num(d, "peak", where), _num(d, "rise", where, nonneg=True),
                         _num(d, "hold", where, nonneg=True), _num(d, "fall", where, nonneg=True),
                         _num(d, "start", where, 0.0, nonneg=True), fac * base,
                         fac * _num(d, "final", where, base), _transition_kind(d, where))
    if shape == "points":
        tt, vv = d.get("time"), d.get("value")
        for key, arr in (("time", tt), ("value", vv)):
            if not isinstance(arr, list) or not arr or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) for x in arr):
                raise _err(where, f"{key} = {arr!r} (rule: non-empty list of numbers)")
        if len(tt) != len(vv):
            raise _err(where, f"time has {len(tt)} entries, value {len(vv)} (rule: equal "
                              f"lengths)")
        t = np.asarray(tt, float)
        _check_time(t, where, "time")
        v = fac * np.asarray(vv, float)
        if not np.all(np.isfinite(v)):
            raise _err(where, "value contains a non-finite number (rule: finite)")
        return Points(tuple(t), tuple(v), _interp_kind(d, where))
    if shape == "csv":
        return _csv_profile(name, d, where, base_dir)
    return ("rigid", d.get("source"))  # resolved in _resolve_rigid


_HEADER = HEADER


def read_csv_series(path: Path, column: str, time_column: str, si_unit: str,
                    where: str) -> tuple[np.ndarray, np.ndarray]:
    """Time [s] and values (SI) of one column of a CSV file whose header gives units in
    brackets, e.g. ``time [s],carrier.w_in [rpm]``; '#' lines are comments."""
    try:
        lines = [ln for ln in path.read_text().splitlines() if ln.strip() and
                 not ln.lstrip().startswith("#")]
    except OSError as e:
        raise _err(where, f"file = {str(path)!r} cannot be read ({e.strerror})") from None
    if len(lines) < 2:
        raise _err(where, f"file {path.name}: needs a header and at least one row")
    header = next(csv.reader([lines[0]]))
    cols = {}
    for h in header:
        m = _HEADER.match(h)
        if not m:
            raise _err(where, f"file {path.name}: header {h!r} (rule: 'name [unit]')")
        cols[m.group(1)] = (len(cols), m.group(2))
    for key, si in ((time_column, "s"), (column, si_unit)):
        if key not in cols:
            raise _err(where, f"file {path.name}: column {key!r} not in header "
                              f"{list(cols)} (rule: present)")
        if cols[key][1] is None:
            raise _err(where, f"file {path.name}: column {key!r} has no unit (rule: header "
                              f"'{key} [unit]', SI unit {si})")
    try:
        data = np.loadtxt(lines[1:], delimiter=",", ndmin=2, dtype=float)
    except ValueError as e:
        raise _err(where, f"file {path.name}: {e} (rule: numeric rows)") from None
    if data.shape[1] != len(cols):
        raise _err(where, f"file {path.name}: rows have {data.shape[1]} fields, header "
                          f"{len(cols)} (rule: equal)")
    it, ic = cols[time_column][0], cols[column][0]
    t = data[:, it] * unit_factor(cols[time_column][1], "s", f"{where} ({path.name} time)")
    v = data[:, ic] * unit_factor(cols[column][1], si_unit, f"{where} ({path.name} {column})")
    _check_time(t, where, f"file {path.name} column {time_column!r}")
    if not np.all(np.isfinite(v)):
        raise _err(where, f"file {path.name} column {column!r} has a non-finite value "
                          f"(rule: finite)")
    return t, v


def _csv_profile(name: str, d: dict, where: str, base_dir: Path) -> Series:
    f = d.get("file")
    if not isinstance(f, str):
        raise _err(where, f"file = {f!r} (rule: path string)")
    path = resolve_path(f, base_dir, where, "file")
    t, v = read_csv_series(path, d.get("column", name), d.get("time_column", "time"),
                           INPUT_UNIT[name], where)
    return Series(tuple(t), tuple(v), _interp_kind(d, where))


def resolve_path(p: str, base_dir: Path, where: str, key: str) -> Path:
    """A path relative to the scenario file's folder, else to the repository root."""
    for cand in (base_dir / p, REPO / p, Path(p)):
        if cand.exists():
            return cand.resolve()
    raise _err(where, f"{key} = {p!r} not found next to the scenario ({base_dir}) nor in the "
                      f"repository ({REPO}) (rule: existing file)")


def _parse_parameters(d: dict, where: str, variables: dict) -> dict:
    out = {}
    for name, val in d.items():
        w = f"{where} {name!r}"
        if name in ("carrier.mode", "sun.mode"):
            raise _err(w, "flange modes go in [flanges] (rule: carrier/sun = 'speed'|'torque')")
        if name == "init.state":
            raise _err(w, "the initial state goes in [initial] (rule: state = 'equilibrium'|"
                          "'rest')")
        if name not in variables:
            close = [n for n in variables if n.split(".")[-1] == name.split(".")[-1]][:4]
            raise _err(w, f"unknown FMU parameter (rule: a parameter of the FMU; similar: "
                          f"{close})")
        var = variables[name]
        if isinstance(val, dict):
            _unknown(val, {"value", "unit"}, w)
            if var.kind != "Real":
                raise _err(w, f"{val!r} (rule: units only for Real parameters)")
            fac = unit_factor(val.get("unit", var.unit or "1"), var.unit or "1", w)
            val = fac * _num(val, "value", w)
        if var.kind == "Real":
            if isinstance(val, bool) or not isinstance(val, (int, float)) or \
                    not math.isfinite(val):
                raise _err(w, f"= {val!r} (rule: finite number in {var.unit or '1'})")
            val = float(val)
        elif var.kind == "Integer":
            if isinstance(val, bool) or not isinstance(val, int):
                raise _err(w, f"= {val!r} (rule: integer)")
        elif not isinstance(val, bool):
            raise _err(w, f"= {val!r} (rule: true or false)")
        out[name] = val
    return out


def _parse_modes(d: dict, where: str) -> dict[str, int]:
    _unknown(d, set(FLANGES), where)
    modes = {"carrier": 1, "sun": 2}  # the FMU's default causality
    for f in FLANGES:
        if f in d:
            v = d[f]
            code = MODE_CODES.get(v, v if v in (1, 2) and not isinstance(v, bool) else None)
            if code is None:
                raise _err(where, f"{f} = {v!r} (rule: 'speed' (1) or 'torque' (2))")
            modes[f] = int(code)
    return modes


def _parse_outputs(v: Any, where: str, names: list[str]) -> tuple[str, ...] | None:
    if v is None:
        return None
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise _err(where, f"outputs = {v!r} (rule: list of output names or '*' patterns)")
    chosen = []
    for pat in v:
        rx = re.compile("^" + re.escape(pat).replace(r"\*", ".*") + "$")
        hit = [n for n in names if rx.match(n)]
        if not hit:
            raise _err(where, f"outputs entry {pat!r} matches no FMU output (rule: output name "
                              f"or pattern, e.g. 'mesh.sp[*].F_n')")
        chosen += [n for n in hit if n not in chosen]
    return tuple(chosen)


def _parse_window(d: dict, key: str, where: str, duration: float):
    if key not in d:
        return None
    w = d[key]
    if not (isinstance(w, list) and len(w) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in w)
            and 0 <= w[0] < w[1]):
        raise _err(where, f"{key} = {w!r} (rule: [t0, t1] in s with 0 <= t0 < t1)")
    return (float(w[0]), min(float(w[1]), duration))


@dataclass(frozen=True)
class StageConstants:
    """What the harness needs of the gear set: N, ratio, z_r, sun base radius, beta_b."""

    n_planets: int
    ratio: float
    z_ring: float
    r_b_sun: float
    beta_b: float


def fmu_adapter_for(config: Path):
    """A fresh GearboxAdapter for ``config``: the FMU's variable table (parameters, inputs,
    outputs) exactly as the slave registers it, without building an FMU."""
    from ..fmu.adapter import GearboxAdapter

    try:
        text = Path(config).read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"config file {config} not found") from None
    return GearboxAdapter(copy.deepcopy(_build_info(text, str(config))))


@functools.lru_cache(maxsize=16)
def _build_info(text: bytes, where: str) -> dict:
    """make_build_info of a config file's content (a case's summary asks for it ~5 times:
    ~11 ms each on the reference stage, most of it the config's validation). Keyed by the
    content, so an edited file is read anew; callers get a deep copy."""
    from ..fmu.adapter import make_build_info

    try:
        raw = tomllib.loads(text.decode())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{where}: invalid TOML: {e}") from None
    return make_build_info(raw)


def stage_constants(config: Path, parameters: dict | None = None) -> StageConstants:
    """Stage constants of ``config`` with FMU parameter overrides applied (SI)."""
    from ..config import parse_config
    from ..gears.geometry import stage_geometry

    ad = fmu_adapter_for(config)
    for k, v in (parameters or {}).items():
        if k in ad.par:
            ad.set_value(k, v)
    cfg = parse_config(ad.config_raw(), str(config))
    if cfg.gear is not None:
        st = stage_geometry(cfg.gear)
        return StageConstants(cfg.n_planets, st.ratio, float(cfg.gear.z_ring), st.sp.r_b_a,
                              st.sp.beta_b)
    ld = cfg.lumped
    return StageConstants(cfg.n_planets, 1 + ld.base_radius_ring / ld.base_radius_sun,
                          float(ld.z_ring or 0), ld.base_radius_sun, ld.base_helix_angle)


def _merge_ci(raw: dict, where: str) -> dict:
    ci = raw.get("ci", {})
    if not isinstance(ci, dict):
        raise _err(where, f"[ci] = {ci!r} (rule: a table)")
    _unknown(ci, _CI_KEYS, f"{where} [ci]")
    out = copy.deepcopy({k: v for k, v in raw.items() if k != "ci"})
    sc = out.setdefault("scenario", {})
    for k in ("description", "duration", "step"):
        if k in ci:
            sc[k] = ci[k]
    for k in ("parameters", "inputs", "summary", "plots"):
        if k in ci:
            if not isinstance(ci[k], dict):
                raise _err(where, f"[ci.{k}] = {ci[k]!r} (rule: a table)")
            out.setdefault(k, {}).update(copy.deepcopy(ci[k]))
    return out


def parse_scenario(raw: dict, source: Path | None = None, ci: bool = False) -> Scenario:
    """Validate a raw scenario dict (as read from TOML); ``ci`` selects the [ci] variant."""
    where = str(source) if source else "<scenario>"
    base_dir = source.parent if source else Path.cwd()
    if not isinstance(raw, dict):
        raise _err(where, "not a table")
    _unknown(raw, _TOP_KEYS, where)
    if ci:
        raw = _merge_ci(raw, where)
    elif "ci" in raw:
        _merge_ci(raw, where)  # validate the CI table even when not selected
    sc = _table(raw, "scenario", where)
    _unknown(sc, _SCENARIO_KEYS, f"{where} [scenario]")
    w = f"{where} [scenario]"
    name = sc.get("name", source.stem if source else "scenario")
    desc = sc.get("description", "")
    for k, v in (("name", name), ("description", desc)):
        if not isinstance(v, str):
            raise _err(w, f"{k} = {v!r} (rule: string)")
    duration = _num(sc, "duration", w, positive=True)
    step = _num(sc, "step", w, 1e-3, positive=True)
    n = duration / step
    if step > duration or abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise _err(w, f"duration = {duration!r} s is not a whole number of steps of "
                      f"{step!r} s (rule: duration / step integer)")
    cfg_rel = sc.get("config", DEFAULT_CONFIG)
    if not isinstance(cfg_rel, str):
        raise _err(w, f"config = {cfg_rel!r} (rule: path string)")
    config = resolve_path(cfg_rel, base_dir, w, "config")
    ad = fmu_adapter_for(config)
    variables = {v.name: v for v in ad.params}
    out_names = [v.name for v in ad.outputs]
    modes = _parse_modes(_table(raw, "flanges", where), f"{where} [flanges]")
    params = _parse_parameters(_table(raw, "parameters", where), f"{where} [parameters]",
                               variables)
    initial = _table(raw, "initial", where)
    _unknown(initial, {"state"}, f"{where} [initial]")
    state = initial.get("state", "equilibrium")
    if state not in INITIAL_STATES:
        raise _err(f"{where} [initial]", f"state = {state!r} (rule: one of "
                                         f"{sorted(INITIAL_STATES)})")
    if state != "equilibrium":
        params["init.state"] = INITIAL_STATES[state]
    const = stage_constants(config, params)
    outputs = _parse_outputs(sc.get("outputs"), w, out_names)
    # inputs: exactly the ones the modes read
    tab = dict(_table(raw, "inputs", where))
    used = [MODE_INPUT[(f, modes[f])] for f in FLANGES]
    replayed = {}
    if "replay" in tab:  # recorded inputs through a channel map (studies/replay.py)
        replayed = parse_replay(tab.pop("replay"), f"{where} [inputs.replay]", base_dir,
                                duration)
        for k in replayed:
            if k in tab:
                raise _err(f"{where} [inputs.{k!r}]", f"given as a profile and by "
                           f"[inputs.replay] (rule: one source per input)")
    for k in list(tab) + list(replayed):
        wi = f"{where} [inputs.{k!r}]"
        if k not in INPUTS:
            raise _err(wi, f"unknown input (rule: one of {list(INPUTS)})")
        if k not in used and k not in LOAD_INPUTS:
            f = k.split(".")[0]
            raise _err(wi, f"given but {f}.mode = {modes[f]} ({MODE_NAMES[modes[f]]}-driven) "
                           f"does not read it (rule: profiles only for the inputs the modes use: "
                           f"{used})")
    profiles = {}
    for k in used:
        wi = f"{where} [inputs.{k!r}]"
        if k in replayed:
            profiles[k] = replayed[k]
            continue
        if k not in tab:
            f = k.split(".")[0]
            raise _err(wi, f"missing profile (rule: required because {f}.mode = {modes[f]}, "
                           f"{MODE_NAMES[modes[f]]}-driven)")
        profiles[k] = parse_profile(k, tab[k], wi, base_dir)
    for k in LOAD_INPUTS:
        if k in replayed:
            profiles[k] = replayed[k]
        elif k in tab:
            profiles[k] = parse_profile(k, tab[k], f"{where} [inputs.{k!r}]", base_dir)
    _resolve_rigid(profiles, const, where)
    for k, prof in profiles.items():
        p0 = INIT_PARAM.get(k)
        if p0 is not None and p0 in params:
            v0 = float(prof.values(np.array([0.0]))[0])
            if not math.isclose(params[p0], v0, rel_tol=1e-9, abs_tol=1e-12):
                raise _err(f"{where} [parameters] {p0!r}", f"= {params[p0]!r} but the "
                           f"{k} profile starts at {v0!r} (rule: equal, or leave {p0} out: it is "
                           f"taken from the profile)")
    if state == "rest":
        for k, prof in profiles.items():
            v0 = float(prof.values(np.array([0.0]))[0])
            if k.endswith(".w_in") and v0 != 0.0:
                raise _err(f"{where} [initial]", f"state = 'rest' but the {k} profile starts at "
                           f"{v0!r} rad/s (rule: a start from rest needs every speed input 0 "
                           f"at t = 0)")
    for k, prof in profiles.items():
        if isinstance(prof, Series):
            wi = f"{where} [inputs.{k!r}]"
            if prof.time[0] > 0.0 or prof.time[-1] < duration - 1e-12:
                # CSV/points series must cover the run (silently holding a recording is wrong)
                raise _err(wi, f"time series covers [{prof.time[0]!r}, {prof.time[-1]!r}] s "
                               f"(rule: must cover [0, duration = {duration!r}] s)")
    summ = _table(raw, "summary", where)
    _unknown(summ, _SUMMARY_KEYS, f"{where} [summary]")
    summary = {}
    if "reference_carrier_torque" in summ:
        summary["reference_carrier_torque"] = _num(summ, "reference_carrier_torque",
                                                   f"{where} [summary]", positive=True)
    if "steady_min_cycles" in summ:
        summary["steady_min_cycles"] = _num(summ, "steady_min_cycles", f"{where} [summary]",
                                            positive=True)
    pl = _table(raw, "plots", where)
    _unknown(pl, _PLOT_KEYS, f"{where} [plots]")
    plots = {}
    if "spectrum" in pl:
        if pl["spectrum"] not in out_names:
            raise _err(f"{where} [plots]", f"spectrum = {pl['spectrum']!r} (rule: an FMU output "
                                           f"name)")
        plots["spectrum"] = pl["spectrum"]
    for k in ("spectrum_window", "angle_window", "zoom_window"):
        win = _parse_window(pl, k, f"{where} [plots]", duration)
        if win is not None:
            plots[k] = win
    return Scenario(name=name + ("_ci" if ci else ""), description=desc, source=source,
                    config=config, modes=modes, parameters=params, inputs=profiles,
                    duration=duration, step=step, outputs=outputs, n_planets=const.n_planets,
                    ratio=const.ratio, z_ring=const.z_ring, summary=summary, plots=plots, ci=ci)


def _resolve_rigid(profiles: dict, const: StageConstants, where: str) -> None:
    for k, p in list(profiles.items()):
        if isinstance(p, tuple) and p[0] == "rigid":
            wi = f"{where} [inputs.{k!r}]"
            other = "sun.w_in" if k == "carrier.w_in" else "carrier.w_in"
            src = p[1] if p[1] is not None else other
            if k not in ("carrier.w_in", "sun.w_in") or src != other:
                raise _err(wi, f"shape = 'rigid' with source = {src!r} (rule: only between the "
                               f"speed inputs, sun.w_in <- carrier.w_in or back)")
            sp = profiles.get(src)
            if sp is None or isinstance(sp, tuple):
                raise _err(wi, f"shape = 'rigid' needs a {src} profile of another shape (rule: "
                               f"both flanges speed-driven, one given explicitly)")
            factor = const.ratio if k == "sun.w_in" else 1.0 / const.ratio
            profiles[k] = Rigid(src, factor, sp)


def load_scenario(path: str | Path, ci: bool = False) -> Scenario:
    """Read and validate a scenario TOML file (``ci``: its short CI variant)."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {path} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: invalid TOML: {e}") from None
    return parse_scenario(raw, path.resolve(), ci=ci)


# ----------------------------------------------------------------------------------------------
# [inputs.replay]: recorded files through a channel map (docs/scenarios.md "Replay")

_REPLAY_KEYS = {"file", "time", "start", "interpolation", "map", "shaft"}
_MAP_KEYS = {"channel", "scale", "unit"}
_SHAFT_KEYS = {"thrust", "shear_y", "shear_z", "moment_y", "moment_z", "load_position",
               "main_bearing", "thrust_to_gearbox", "moment_to_gearbox", "scale"}


def _channel(rec: Recording, name: str, si_unit: str, unit: str | None, where: str
             ) -> np.ndarray:
    """One channel in SI: the file's unit, or ``unit`` from the map if the file has none."""
    if name not in rec.columns:
        raise _err(where, f"channel {name!r} not in file {rec.path.name} (rule: one of "
                          f"{sorted(rec.columns)})")
    fu = rec.units.get(name)
    if fu is not None and unit is not None and fu != unit:
        raise _err(where, f"unit = {unit!r} but file {rec.path.name} gives {name} in {fu!r} "
                          f"(rule: equal, or leave unit out)")
    u = fu if fu is not None else unit
    if u is None:
        raise _err(where, f"channel {name!r} of file {rec.path.name} has no unit (rule: a unit "
                          f"in the file's header/unit row or 'unit' in the map; SI {si_unit})")
    if u not in FILE_UNITS:
        raise _err(where, f"channel {name!r} unit {u!r} is unknown (rule: one of "
                          f"{sorted(FILE_UNITS)})")
    si, fac = FILE_UNITS[u]
    if si != si_unit:
        raise _err(where, f"channel {name!r} unit {u!r} is {si}, not {si_unit} (rule: unit of "
                          f"the input's quantity)")
    v = rec.columns[name] * fac
    if not np.all(np.isfinite(v)):
        raise _err(where, f"channel {name!r} has a non-finite value (rule: finite)")
    return v


def parse_replay(d: dict, where: str, base_dir: Path, duration: float) -> dict[str, Series]:
    """The ``[inputs.replay]`` table -> {FMU input: Series (SI, file time shifted by -start)}."""
    if not isinstance(d, dict):
        raise _err(where, f"{d!r} (rule: a table with 'file' and 'map' and/or 'shaft')")
    _unknown(d, _REPLAY_KEYS, where)
    f = d.get("file")
    if not isinstance(f, str):
        raise _err(where, f"file = {f!r} (rule: path string)")
    try:
        rec = read_recording(resolve_path(f, base_dir, where, "file"))
    except RecordingError as e:
        raise _err(where, str(e)) from None
    is_fast = rec.path.suffix.lower() in (".out", ".outb")
    tname = d.get("time", "Time" if is_fast else "time")
    start = _num(d, "start", where, 0.0, nonneg=True)
    interp = _interp_kind(d, where)
    t = _channel(rec, tname, "s", None, f"{where} time") - start
    _check_time(t, where, f"file {rec.path.name} channel {tname!r}")
    if t[0] > 1e-12 or t[-1] < duration - 1e-9:
        raise _err(where, f"file {rec.path.name} covers [{float(t[0] + start)!r}, "
                          f"{float(t[-1] + start)!r}] "
                          f"s, start = {start!r} s (rule: must cover [start, start + duration = "
                          f"{start + duration!r}] s)")
    out: dict[str, np.ndarray] = {}
    mp = d.get("map", {})
    if not isinstance(mp, dict):
        raise _err(where, f"map = {mp!r} (rule: a table input -> {{channel, scale, unit}})")
    for name, m in mp.items():
        wm = f"{where} map.{name!r}"
        if name not in INPUTS:
            raise _err(wm, f"unknown input (rule: one of {list(INPUTS)})")
        if isinstance(m, str):
            m = {"channel": m}
        if not isinstance(m, dict) or not isinstance(m.get("channel"), str):
            raise _err(wm, f"{m!r} (rule: a channel name or a table with 'channel')")
        _unknown(m, _MAP_KEYS, wm)
        unit = m.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise _err(wm, f"unit = {unit!r} (rule: string)")
        out[name] = _num(m, "scale", wm, 1.0) * _channel(rec, m["channel"], INPUT_UNIT[name],
                                                         unit, wm)
    for fl in FLANGES:
        if f"{fl}.w_in" in out and f"{fl}.tau_in" in out:
            raise _err(f"{where} map", f"both {fl}.w_in and {fl}.tau_in are mapped (rule: "
                                       f"never a speed and a torque on the same flange)")
    if "shaft" in d:
        out.update(_parse_shaft(d["shaft"], f"{where} shaft", rec, set(out)))
    if not out:
        raise _err(where, "neither map nor shaft feeds an input (rule: at least one)")
    return {k: Series(tuple(t), tuple(v), interp) for k, v in out.items()}


def _parse_shaft(s: dict, where: str, rec: Recording, mapped: set) -> dict[str, np.ndarray]:
    """The ``shaft`` sub-table: ElastoDyn shaft channels -> carrier load inputs (SI)."""
    if not isinstance(s, dict):
        raise _err(where, f"{s!r} (rule: a table)")
    _unknown(s, _SHAFT_KEYS, where)
    clash = sorted(mapped & set(LOAD_INPUTS))
    if clash:
        raise _err(where, f"map also feeds {clash} (rule: the carrier loads come from either "
                          f"map or shaft)")
    n = len(next(iter(rec.columns.values())))
    scale = _num(s, "scale", where, 1.0)

    def ch(key: str, si: str) -> np.ndarray:
        name = s.get(key)
        if name is None:
            return np.zeros(n)
        if not isinstance(name, str):
            raise _err(where, f"{key} = {name!r} (rule: a channel name)")
        return scale * _channel(rec, name, si, None, f"{where} {key}")

    F_s = np.array([ch("thrust", "N"), ch("shear_y", "N"), ch("shear_z", "N")])
    M_s = np.array([ch("moment_y", "N.m"), ch("moment_z", "N.m")])
    zl = _num(s, "load_position", where)
    mb = s.get("main_bearing", "none")
    if mb == "none":
        zmb = None
    else:
        zmb = _num(s, "main_bearing", where)
        if not zmb < 0.0 or zmb == zl:
            raise _err(where, f"main_bearing = {mb!r} m (rule: 'none' or a position < 0 m "
                              f"upwind of the gearbox load point, not at load_position)")
    share = _num(s, "thrust_to_gearbox", where, 0.0 if zmb is not None else 1.0)
    if not 0.0 <= share <= 1.0:
        raise _err(where, f"thrust_to_gearbox = {share!r} (rule: 0 <= value <= 1)")
    msh = _num(s, "moment_to_gearbox", where, 0.0)
    if not 0.0 <= msh <= 1.0 or (zmb is None and msh != 0.0):
        raise _err(where, f"moment_to_gearbox = {msh!r} (rule: 0 <= value <= 1, and only with "
                          f"a main_bearing position: without one the gearbox takes it all)")
    F, M = shaft_to_gearbox(F_s, M_s, zl, zmb, share, msh)
    return {"carrier.F_x_in": F[0], "carrier.F_y_in": F[1], "carrier.F_z_in": F[2],
            "carrier.M_x_in": M[0], "carrier.M_y_in": M[1]}
