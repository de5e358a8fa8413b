"""FMU behaviour without pythonfmu: parameters -> config -> model -> Simulator, inputs held over
communication steps, outputs, state and error policy. The pythonfmu slave class
(:mod:`fmu_gearbox.planetary_gearbox_fmu`) only forwards callbacks here.

Error policy (nothing is ever raised to the caller): setters store values and flag bad ones
(non-finite, wrong type); exit_initialization validates the whole configuration; do_step
rejects flagged inputs, a wrong current time, a non-positive step, and rolls back a step that
fails to converge. Each failure returns False with a message naming the variable, the value
and the rule, and leaves the last valid state untouched.
"""
from __future__ import annotations

import copy
import json
import math
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..config import FLANK_SIDES, DampingOptions, get_path, normalize_units, parse_config, set_path
from ..errors import ConfigError, SolverError
from .interface import _SUP, CALCULATED, INIT_STATES, INPUTS, LOAD_INPUTS, Var, outputs, \
    parameters

BUILD_INFO = "fmu_gearbox_build.json"
PREBUILT = "fmu_gearbox_model.pkl"

_DEFAULTS = {
    ("flanges", "carrier", "mode"): "speed", ("flanges", "sun", "mode"): "torque",
    ("damping", "ratio"): 0.005, ("solver", "h"): 1e-4, ("solver", "scheme"): "newmark",
    ("solver", "hht_alpha"): 0.0, ("solver", "max_contact_iterations"): 30,
    ("solver", "input_hold"): "linear",
    ("gravity", "enabled"): False, ("gravity", "vector", 0): 0.0,
    ("gravity", "vector", 1): -9.81, ("gravity", "vector", 2): 0.0,
    ("gear", "addendum_factor"): 1.0, ("gear", "dedendum_factor"): 1.25,
    ("gear", "tip_shortening"): True, ("gear", "backlash_sp"): 0.0,
    ("gear", "backlash_rp"): 0.0, ("gear", "x_planet"): 0.0, ("gear", "sun_hand"): "right",
    ("material", "youngs_modulus"): 2.06e11, ("material", "poisson"): 0.3,
    ("material", "density"): 7850.0, ("mesh", "model"): "potential_energy",
    ("mesh", "slices"): 16, ("mesh", "carrier_windup_side"): "z-",
    **{("mesh", f"relief_shape_{side}"): "linear" for side in FLANK_SIDES},
    # damping by element class (config.DampingOptions)
    ("damping", "model"): DampingOptions.model, ("damping", "mesh_ratio"):
    DampingOptions.mesh_ratio, ("damping", "bearing_ratio"): DampingOptions.bearing_ratio,
    ("damping", "shaft_ratio"): DampingOptions.shaft_ratio,
}


def _default(var: Var, raw: dict):
    if var.path is None:
        return 0.0
    v = get_path(raw, var.path, _DEFAULTS.get(var.path))
    if v is None:
        return 0.0 if var.kind == "Real" else (False if var.kind == "Boolean" else 0)
    if var.enum is not None:
        inv = {s: k for k, s in var.enum.items()}
        return inv.get(v, 0)
    return v


def interface_digest(adapter: "GearboxAdapter") -> str:
    """Hash of the variable table (names, kinds, order) this package gives the FMU."""
    import hashlib
    table = [(v.name, v.kind) for v in
             list(adapter.params) + list(adapter.inputs) + list(adapter.calculated) +
             list(adapter.outputs)]
    return hashlib.sha256(json.dumps(table).encode()).hexdigest()[:16]


class GearboxAdapter:
    """State and behaviour of one FMU instance."""

    def __init__(self, build_info: dict, prebuilt=None):
        self.raw = build_info["config"]  # SI-normalised raw config
        self.n_planets = int(build_info["n_planets"])
        self.has_gear = "gear" in self.raw
        self.params = parameters(self.has_gear, self.n_planets, self.raw.get("ring"))
        if build_info.get("flange_modes", "enumeration") == "integer":
            # built for masters that cannot set Enumeration variables (libcosim): the modes
            # become plain Integers, same codes, same value references
            self.params = [replace(v, declared_type=None) if v.declared_type else v
                           for v in self.params]
        self.inputs = INPUTS
        self.calculated = CALCULATED if self.has_gear else CALCULATED[:1]
        self.outputs = outputs(self.n_planets, self.raw.get("ring"))
        self.par = {v.name: _default(v, self.raw) for v in self.params}
        ic = build_info.get("init", {})
        for k in ("carrier_w", "carrier_tau", "sun_w", "sun_tau", "tau_twist", "phi_c"):
            self.par[f"init.{k}"] = float(ic.get(k, 0.0))
        self.par["init.state"] = int(ic.get("state", 0))
        self.inp = {v.name: 0.0 for v in self.inputs}
        self.inp["carrier.w_in"] = self.par["init.carrier_w"]
        self.inp["carrier.tau_in"] = self.par["init.carrier_tau"]
        self.inp["sun.w_in"] = self.par["init.sun_w"]
        self.inp["sun.tau_in"] = self.par["init.sun_tau"]
        self.inp_set = set()  # inputs set by the master before initialization
        self.bad: dict[str, str] = {}  # variable -> reason (flagged by setters)
        self.calc = {v.name: 0.0 for v in self.calculated}
        self.y = np.zeros(len(self.outputs))
        self.sim = None
        self.failed: str | None = None
        self.initialized = False
        self.prebuilt = prebuilt  # (raw config, model) or None
        self.prebuilt_path: Path | None = None  # pickled prebuilt model, loaded when first needed
        # Initialization Mode: the initial equilibrium is solved on the first read of an output
        # (or calculated parameter) and again after any change; exit_initialization reuses it
        self.stale = True  # a parameter or input changed since the last initial solution
        self.model_raw: dict | None = None  # config of the model self.sim runs
        self.init_error: str | None = None  # why the last initial solution failed
        self.revision = 0  # counts changes by set_value and set_state: a retry from a repeat
        self.last_rejected = None  # (time, step, revision) of the last rejected doStep
        self.stuck = False  # after a rejected doStep: no retry can succeed
        self.messages: list[tuple[str, str]] = []  # (status, text) to be logged
        built = build_info.get("interface")
        if built is not None and built != interface_digest(self):
            # the host process imported another fmu_gearbox than the one bundled in this FMU:
            # its variable table would not match the modelDescription's value references
            self.failed = (f"interface mismatch: this FMU was built with variable table {built}, "
                           f"the fmu_gearbox loaded in this process gives "
                           f"{interface_digest(self)} (rule: load the FMU in a process without "
                           f"another fmu_gearbox version imported, or rebuild it)")

    # --- variable access -------------------------------------------------------------------
    def set_value(self, name: str, value) -> None:
        """Store a value; never raises. Bad values are flagged and rejected later. Only a
        change counts as a new revision: a master that sets the same inputs again before
        retrying a rejected step (fmpy's simulate_fmu does, forever) repeats that step."""
        if not self.initialized:
            self.stale = True
        if name in self.inp:
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                why = f"input {name} = {value!r} (rule: finite number)"
                if self.bad.get(name) != why:
                    self.revision += 1
                self.bad[name] = why
                return
            v = float(value)
            if self.inp[name] != v or name in self.bad:
                self.revision += 1
                self.bad.pop(name, None)
                self.inp[name] = v
            if not self.initialized:
                self.inp_set.add(name)
            return
        before = (self.par.get(name), self.bad.get(name))
        self._set_parameter(name, value)
        if (self.par.get(name), self.bad.get(name)) != before:
            self.revision += 1

    def _set_parameter(self, name: str, value) -> None:
        var = next((v for v in self.params if v.name == name), None)
        if var is None:
            self.messages.append(("error", f"{name} is not settable"))
            return
        if self.initialized and var.variability != "tunable":
            self.messages.append(("error", f"parameter {name} is fixed after initialization "
                                           f"(value {value!r} ignored)"))
            return
        if var.kind == "Real" and (not isinstance(value, (int, float)) or not math.isfinite(value)):
            self.bad[name] = f"parameter {name} = {value!r} (rule: finite number)"
            return
        if var.name == "solver.h" and self.initialized:
            if not value > 0:
                self.bad[name] = f"parameter solver.h = {value!r} (rule: positive step in s)"
                return
            self.bad.pop(name, None)
            self.par[name] = float(value)
            if self.sim is not None:
                self.sim.h = float(value)
            return
        self.bad.pop(name, None)
        self.par[name] = value

    def get_value(self, name: str):
        if name in self.inp:
            return self.inp[name]
        if name in self.par:
            return self.par[name]
        if name in self.calc:
            return self.calc[name]
        return float(self.y[self._out_index[name]])

    @property
    def _out_index(self) -> dict:
        if not hasattr(self, "_oi"):
            self._oi = {v.name: i for i, v in enumerate(self.outputs)}
        return self._oi

    # --- configuration -----------------------------------------------------------------
    def config_raw(self) -> dict:
        """The SI raw config implied by the current parameter values."""
        raw = copy.deepcopy(self.raw)
        for var in self.params:
            if var.path is None:
                continue
            val = self.par[var.name]
            if var.enum is not None:
                if val not in var.enum:
                    raise ConfigError(f"parameter {var.name} = {val} (rule: one of "
                                      f"{sorted(var.enum)} = {list(var.enum.values())})")
                val = var.enum[val]
            elif var.kind == "Boolean":
                val = bool(val)
            elif var.kind == "Integer":
                val = int(val)
            else:
                val = float(val)
            if isinstance(var.path[-1], int) and var.zero_is_derived:
                continue  # per-planet bearing overrides: below, once support.planet is set
            if var.zero_is_derived and val == 0.0:
                d = get_path(raw, var.path[:-1], None)
                if isinstance(d, dict):
                    d.pop(var.path[-1], None)
                continue
            set_path(raw, var.path, val)
        # per-planet bearing override support.planet_<j>.*: a component 0 means "as
        # support.planet" (its current value, not the build-time one); all zero = no override
        planet = list(get_path(raw, ("supports", "planet")))
        for j in range(1, self.n_planets + 1):
            vals = [float(self.par[f"support.planet_{j}.{c}"]) for c in _SUP]
            if all(v == 0.0 for v in vals):
                raw.get("supports", {}).pop(f"planet_{j}", None)
            else:
                set_path(raw, ("supports", f"planet_{j}"),
                         [v if v != 0.0 else planet[i] for i, v in enumerate(vals)])
        for b in ("sun", "planet", "carrier", "ring"):
            if get_path(raw, ("bodies", b)) == {}:
                raw["bodies"].pop(b)
        return raw

    # --- FMI life cycle -------------------------------------------------------------------
    def prepare_initial(self, context: str = "initial outputs not computed") -> bool:
        """Initialization Mode: solve the initial equilibrium for the current parameters and
        inputs if anything changed since the last solution (outputs and calculated parameters
        then carry its values). On failure the last values stay and a message starting with
        ``context`` is queued. Never raises; True if a valid solution is at hand."""
        if self.initialized or not self.stale:
            return self.init_error is None and self.sim is not None
        self.stale = False
        try:
            sim, y, model = self._solve_initial()
        except (ConfigError, SolverError, ValueError, np.linalg.LinAlgError) as e:
            self.init_error = str(e)
        except Exception as e:  # noqa: BLE001 - never let an exception reach the master
            self.init_error = f"{type(e).__name__}: {e}"
        else:
            self.sim, self.y, self.init_error = sim, y, None
            self._fill_calculated(model)
            return True
        self.sim = None
        self.messages.append(("error", f"{context}: {self.init_error}"
                              + ("" if context.startswith("initialization failed") else
                                 " (outputs keep their last values)")))
        return False

    def _solve_initial(self):
        """(Simulator at t = 0, outputs, model) for the current values; raises on any problem."""
        if self.failed is not None and self.failed.startswith("interface mismatch"):
            raise ConfigError(self.failed)
        if self.bad:
            raise ConfigError("; ".join(self.bad.values()))
        # the modelDescription's min/max first, so the message names the FMU variable
        broken = [m for m in (v.violation(self.par[v.name]) for v in self.params) if m]
        if broken:
            raise ConfigError("; ".join(broken))
        from ..sim.solver import Simulator
        model = self._model()
        sim = Simulator(model)
        state = self.par["init.state"]
        if state not in INIT_STATES:
            raise ConfigError(f"parameter init.state = {state!r} (rule: one of "
                              f"{sorted(INIT_STATES)} = {list(INIT_STATES.values())})")
        y = sim.initialize(0.0, self._flange_inputs(initial=True), phi0=self.par["init.phi_c"],
                           tau_start=self.par["init.tau_twist"], rest=state == 1)
        return sim, y, model

    def _model(self):
        """The lumped model of the current parameters: the prebuilt one when they are the
        build's, else :func:`model_for` (built now, or a copy of this process's earlier build
        of the same parameters); remembered with its config as ``self.model_raw``. Raises on
        invalid parameters."""
        raw = self.config_raw()
        if self.prebuilt is None and self.prebuilt_path is not None and \
                self.prebuilt_path.exists():
            with open(self.prebuilt_path, "rb") as f:
                self.prebuilt = pickle.load(f)
        if self.prebuilt is not None and self.prebuilt[0] == raw:
            parse_config(raw, "FMU parameters")  # validated as always
            model = self.prebuilt[1]
        else:
            model = model_for(raw, "FMU parameters")
        self.model_raw = raw
        return model

    def exit_initialization(self) -> bool:
        """Leave Initialization Mode with the initial equilibrium of the latest values (solved
        now unless a read in Initialization Mode already solved it for exactly these values);
        False (with a message) on failure."""
        if self.failed is not None and self.failed.startswith("interface mismatch"):
            self.messages.append(("error", f"initialization failed: {self.failed}"))
            return False
        if self.stale:
            self.prepare_initial("initialization failed")
        elif self.init_error is not None:
            self.messages.append(("error", f"initialization failed: {self.init_error}"))
        if self.init_error is not None or self.sim is None:
            self.failed = self.init_error or "no model"
            return False
        self.initialized = True
        self.failed = None
        return True

    def _flange_inputs(self, initial: bool = False):
        from ..sim.solver import FlangeInputs
        vals = {}
        for name, init in (("carrier.w_in", "init.carrier_w"), ("carrier.tau_in", "init.carrier_tau"),
                           ("sun.w_in", "init.sun_w"), ("sun.tau_in", "init.sun_tau")):
            if initial and name not in self.inp_set:
                vals[name] = float(self.par[init])
            else:
                vals[name] = self.inp[name]
        return FlangeInputs(vals["carrier.w_in"], vals["carrier.tau_in"], vals["sun.w_in"],
                            vals["sun.tau_in"], *(self.inp[n] for n in LOAD_INPUTS))

    def _fill_calculated(self, model) -> None:
        self.calc["derived.ratio"] = model.kin.ratio
        st = model.stage
        if st is None:
            return
        fl = model.flanks
        drive = ~fl.back
        self.calc.update({
            "derived.x_sun": st.x_sun, "derived.x_ring": st.x_ring,
            "derived.alpha_wt_sp": st.sp.alpha_wt, "derived.alpha_wt_rp": st.rp.alpha_wt,
            "derived.beta_b": st.sp.beta_b, "derived.eps_alpha_sp": st.sp.eps_alpha,
            "derived.eps_alpha_rp": st.rp.eps_alpha, "derived.eps_beta": st.sp.eps_beta,
            "derived.phase_sun_ring": st.phasing.sun_ring,
            "derived.k_mean_sp": float(fl.mean_stiffness[drive & (fl.mesh == 0)].mean()),
            "derived.k_mean_rp": float(fl.mean_stiffness[drive & (fl.mesh == 1)].mean()),
            "derived.mass_sun": model.masses["sun"].mass,
            "derived.mass_planet": model.masses["planet"].mass,
            "derived.mass_ring": model.masses["ring"].mass,
            "derived.mass_carrier": model.masses["carrier"].mass})

    def do_step(self, current_time: float, step_size: float) -> bool:
        """One communication step; False (fmi2Discard) with a message on any problem. After a
        rejection ``stuck`` says whether no retry can succeed: the instance is not initialized,
        or the master repeated a rejected step unchanged (same time, step and values; the FMU
        is deterministic, so it would be rejected forever)."""
        if self._step(current_time, step_size):
            self.last_rejected = None
            return True
        key = (current_time, step_size, self.revision)
        self.stuck = self.failed is not None or self.sim is None or not self.initialized or \
            key == self.last_rejected
        self.last_rejected = key
        return False

    def _step(self, current_time: float, step_size: float) -> bool:
        if self.failed is not None or self.sim is None or not self.initialized:
            self.messages.append(("error", f"doStep rejected: the instance is not initialized "
                                           f"({self.failed or 'no model'})"))
            return False
        if self.bad:
            self.messages.append(("error", "doStep rejected: " + "; ".join(self.bad.values())
                                  + " — the state is unchanged; set valid values and retry"))
            return False
        st = self.sim.state
        if not (isinstance(step_size, float) or isinstance(step_size, int)) or \
                not math.isfinite(step_size) or step_size <= 0.0:
            self.messages.append(("error", f"doStep rejected: communicationStepSize = "
                                           f"{step_size!r} (rule: positive finite)"))
            return False
        tol = 1e-9 * max(1.0, abs(st.t)) + 1e-12
        if not math.isfinite(current_time) or abs(current_time - st.t) > tol:
            self.messages.append(("error", f"doStep rejected: currentCommunicationPoint = "
                                           f"{current_time!r} but the FMU is at t = {st.t!r} "
                                           f"(rule: equal; restore a state to go back)"))
            return False
        # Simulator.advance_u is transactional: on any error the state (and self.y, which
        # it writes in place: no allocation per step) is the one before the call, so nothing
        # needs to be saved here (a copy per step cost ~3 us)
        t0 = st.t
        try:
            self.sim.advance_u(t0 + step_size, self._input_vector(), out=self.y)
            return True
        except (SolverError, ConfigError, FloatingPointError, ValueError,
                np.linalg.LinAlgError) as e:
            self.messages.append(("error", f"doStep from t = {t0} with h = {step_size} "
                                           f"failed: {e}; state kept"))
            return False
        except Exception as e:  # noqa: BLE001
            self.messages.append(("error", f"doStep failed: {type(e).__name__}: {e}; state "
                                           f"kept"))
            return False

    def _input_vector(self) -> tuple:
        i = self.inp
        return (i["carrier.w_in"], i["carrier.tau_in"], i["sun.w_in"], i["sun.tau_in"],
                i["carrier.F_x_in"], i["carrier.F_y_in"], i["carrier.F_z_in"],
                i["carrier.M_x_in"], i["carrier.M_y_in"])

    # --- state ---------------------------------------------------------------------------
    def get_state(self) -> dict:
        return {"par": dict(self.par), "inp": dict(self.inp), "inp_set": set(self.inp_set),
                "bad": dict(self.bad), "y": self.y.copy(), "calc": dict(self.calc),
                "failed": self.failed, "initialized": self.initialized,
                "sim": None if self.sim is None else self.sim.get_state(),
                "h": None if self.sim is None else self.sim.h}

    def set_state(self, s: dict) -> None:
        """Restore a state of get_state, also into an instance whose model was built for other
        parameters or not built at all (FMI 2.0 allows fmi2SetFMUstate in any state after
        instantiation): the simulator is rebuilt for the saved parameters when needed. Never
        raises; if that rebuild fails, the instance keeps its state and logs why."""
        keep = self.get_state(), self.sim, self.model_raw
        try:
            self._restore(s)
        except Exception as e:  # noqa: BLE001 - a callback must never raise (fmi2Fatal)
            self.sim, self.model_raw = keep[1], keep[2]
            self._restore(keep[0], rebuild=False)
            self.messages.append(("error", f"setFMUstate: the saved state cannot be restored "
                                           f"here ({type(e).__name__}: {e}); the instance "
                                           f"keeps its state"))

    def _restore(self, s: dict, rebuild: bool = True) -> None:
        self.revision += 1
        self.par = dict(s["par"])
        self.inp = dict(s["inp"])
        self.inp_set = set(s["inp_set"])
        self.bad = dict(s["bad"])
        self.y = s["y"].copy()
        self.calc = dict(s["calc"])
        self.failed = s["failed"]
        self.initialized = s["initialized"]
        if not self.initialized:
            self.stale = True  # Initialization Mode: the next read solves again
        if s["sim"] is not None:
            if rebuild and (self.sim is None or self.model_raw != self.config_raw()):
                from ..sim.solver import Simulator
                self.sim = Simulator(self._model())  # the model the state was saved with
            self.sim.set_state(s["sim"])
            self.sim.h = s["h"]


# models built in this process: canonical SI raw config -> pickled model, newest last. A sweep's
# worker builds each case's model in the FMU (initialization) and again for the case's summary
# (studies.harness.scenario_model), 50-130 ms each on the reference stage; the second is a copy
_MODELS: dict[str, bytes] = {}
MODELS_KEPT = 8


def model_for(raw: dict, source: str):
    """``build_model(parse_config(raw, source))`` for an SI raw config, built once per process
    and config: a later call gets a copy (unpickled, ~1 ms; no object shared between callers)
    of the first build, with ``config.source`` set to ``source``. Raises what parse_config
    and build_model raise (nothing is kept then)."""
    # parse_config names the config after the source's stem when [meta] has no name
    named = isinstance(raw.get("meta"), dict) and "name" in raw["meta"]
    key = json.dumps([raw, None if named else Path(source).stem], sort_keys=True, default=repr)
    blob = _MODELS.pop(key, None)
    if blob is None:
        # imported only to build: scipy.optimize loaded into an embedded interpreter corrupts
        # the heap that Py_FinalizeEx frees at a C master's exit (gdb: in scipy _uarray's
        # Function::clear), so the prebuilt path must not load it
        from ..analysis.damping import build_model
        model = build_model(parse_config(raw, source))
        blob = pickle.dumps(model, protocol=pickle.HIGHEST_PROTOCOL)
    else:
        model = pickle.loads(blob)
        if model.config is not None and model.config.source != source:
            model = replace(model, config=replace(model.config, source=source))
    _MODELS[key] = blob
    while len(_MODELS) > MODELS_KEPT:
        del _MODELS[next(iter(_MODELS))]
    return model


def load_build_info(resources: str | None) -> tuple[dict, object]:
    """Build info (config, N) and the prebuilt model from an FMU's resources directory."""
    if resources is None:
        raise FileNotFoundError("no resources directory")
    res = Path(resources)
    info = json.loads((res / BUILD_INFO).read_text())
    return info, res / PREBUILT


FLANGE_MODE_KINDS = ("enumeration", "integer")


def make_build_info(raw_config: dict, init: dict | None = None,
                    flange_modes: str = "enumeration") -> dict:
    """Build info written into the FMU resources by build_fmu.py. ``flange_modes``:
    "enumeration" (FMI 2.0 Enumeration type FlangeMode, the default) or "integer" (plain
    Integer variables, for masters that cannot set Enumerations)."""
    if flange_modes not in FLANGE_MODE_KINDS:
        raise ConfigError(f"flange_modes = {flange_modes!r} (rule: one of {FLANGE_MODE_KINDS})")
    raw = normalize_units(raw_config)
    cfg = parse_config(raw)
    info = {"config": raw, "n_planets": cfg.n_planets, "init": init or {}}
    if flange_modes != "enumeration":  # the default build's info stays as it was
        info["flange_modes"] = flange_modes
    info["interface"] = interface_digest(GearboxAdapter(info))
    return info
