"""Shared plumbing of the drivetrain companion FMUs (rotor, generator): variable tables, never-
raising setters, and the modelDescription additions pythonfmu 0.7.0 lacks (UnitDefinitions,
units on Real variables, InitialUnknowns, ``dependencies=""`` on outputs) — the same approach as
fmu_gearbox/fmu/slave/planetary_gearbox_fmu.py.

This file is bundled into each FMU's resources and each slave loads it *by file path* under a
module name of its own (``wt_rotor_fmu_support``, ``wt_generator_fmu_support``), so two FMUs in
one process never share a module object although the pythonfmu runtime puts every FMU's
resources directory first on ``sys.path`` (an ``import fmu_support`` would pick the first one).
No physics here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

# unit -> SI base-unit exponents (FMI 2.0 UnitDefinitions); the entries shared with
# fmu_gearbox.fmu.interface.UNITS must agree with it (tests/test_drivetrain.py checks)
UNITS = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "kg": {"kg": 1},
    "kg.m": {"kg": 1, "m": 1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "m/s": {"m": 1, "s": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/m3": {"kg": 1, "m": -3},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "W": {"kg": 1, "m": 2, "s": -3},
    "J": {"kg": 1, "m": 2, "s": -2},
}

_KINDS = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
NEVER = 1e9  # [s] event time meaning "never" (a finite number: SSV/XML have no infinity)


@dataclass(frozen=True)
class Sig:
    """One FMU variable: name, type, causality, unit, description, start value, variability
    (parameters: 'fixed' or 'tunable'; others get continuous/discrete from their type)."""

    name: str
    kind: str  # Real | Integer | Boolean
    causality: str  # parameter | input | output | calculatedParameter
    unit: str
    description: str
    start: float | int | bool = 0.0
    variability: str = "fixed"
    # outputs: the inputs its value in Initialization Mode depends on (None: all inputs)
    init_inputs: tuple | None = None


class VarStore:
    """Values of one instance by name, with the never-raise setter policy of the gearbox FMU:
    a bad value (non-finite, fixed parameter after initialization) is flagged, logged, and
    do_step then refuses to run (fmi2Discard) until a valid value is set."""

    def __init__(self, sigs: list[Sig]):
        self.sigs = {s.name: s for s in sigs}
        self.v = {s.name: s.start for s in sigs}
        self.bad: dict[str, str] = {}
        self.messages: list[tuple[Fmi2Status, str]] = []
        self.initialized = False
        # Initialization Mode: outputs (and calculated parameters) are recomputed from the
        # current parameters and inputs by ``refresh`` on the first read after a change
        self.stale = True
        self.refresh = None
        self.revision = 0  # counts changes by set() and state restores: a retry from a repeat
        self.last_rejected = None  # (time, step, revision) of the last rejected doStep

    def get(self, name):
        if self.stale and not self.initialized and self.refresh is not None and \
                self.sigs[name].causality in ("output", "calculatedParameter"):
            self.stale = False
            self.refresh()
        return self.v[name]

    def set(self, name, value) -> None:
        """Store a value; only a change counts as a new revision (a master that sets the same
        inputs again before retrying a rejected step repeats it: see fmu.adapter)."""
        before = (self.v.get(name), self.bad.get(name))
        self._set(name, value)
        if (self.v.get(name), self.bad.get(name)) != before:
            self.revision += 1

    def _set(self, name, value) -> None:
        s = self.sigs[name]
        if not self.initialized:
            self.stale = True
        if s.causality == "parameter" and self.initialized and s.variability != "tunable":
            self.messages.append((Fmi2Status.error, f"parameter {name} is fixed after "
                                                    f"initialization (value {value!r} ignored)"))
            return
        if s.kind == "Real" and not (isinstance(value, (int, float)) and math.isfinite(value)):
            self.bad[name] = f"{name} = {value!r} (rule: finite number in {s.unit})"
            self.messages.append((Fmi2Status.error, self.bad[name]))
            return
        self.bad.pop(name, None)
        self.v[name] = bool(value) if s.kind == "Boolean" else (
            int(value) if s.kind == "Integer" else float(value))


def setup(slave, signals, model_cls, start) -> None:
    """The companions' common construction: the variable store of ``signals`` registered with
    the slave, no model or state before initialization, and outputs valid in Initialization
    Mode (recomputed from the current parameters and inputs on read, via :func:`preview`)."""
    slave.store = VarStore(signals)
    register(slave, slave.store)
    slave.model = None
    slave.x = None
    slave.store.refresh = lambda: preview(slave, model_cls, start)


def register(slave, store: VarStore) -> None:
    """Register every variable of ``store`` with the pythonfmu slave (getters/setters by name)."""
    for s in store.sigs.values():
        caus = Fmi2Causality[s.causality]
        if s.causality in ("parameter", "calculatedParameter"):
            var = Fmi2Variability[s.variability]
        else:
            var = Fmi2Variability.continuous if s.kind == "Real" else Fmi2Variability.discrete
        kw = dict(causality=caus, variability=var, description=s.description,
                  getter=(lambda n=s.name: store.get(n)))
        if s.causality in ("parameter", "input"):
            kw["setter"] = (lambda x, n=s.name: (store.set(n, x), flush(slave, store)))
        slave.register_variable(_KINDS[s.kind](s.name, **kw), nested=False)


def flush(slave, store: VarStore) -> None:
    """Forward queued messages to the FMI logger."""
    for status, msg in store.messages:
        slave.log(msg, status)
    store.messages.clear()


def finish_xml(root: Element, store: VarStore) -> Element:
    """Add UnitDefinitions, units, ``dependencies=""`` on outputs (they are computed from
    states at the end of doStep: no direct feedthrough, so masters see no algebraic loop) and
    InitialUnknowns (outputs and calculated parameters)."""
    units = {s.name: s.unit for s in store.sigs.values() if s.kind == "Real"}
    ud = Element("UnitDefinitions")
    for u in sorted(set(units.values())):
        SubElement(SubElement(ud, "Unit", name=u), "BaseUnit",
                   {k: str(e) for k, e in UNITS[u].items()})
    pos = next(i for i, c in enumerate(list(root)) if c.tag == "CoSimulation") + 1
    root.insert(pos, ud)
    index = {}
    for i, sv in enumerate(root.find("ModelVariables")):
        index[sv.get("name")] = i + 1
        real = sv.find("Real")
        if real is not None and sv.get("name") in units:
            real.set("unit", units[sv.get("name")])
    ms = root.find("ModelStructure")
    outs = ms.find("Outputs")
    for u in (outs if outs is not None else []):
        u.set("dependencies", "")
    # InitialUnknowns with their dependencies on the Knowns of Initialization Mode: the
    # parameters (but the internal step) and, for outputs, the inputs they are computed from
    sigs = store.sigs.values()
    pars = [index[s.name] for s in sigs if s.causality == "parameter" and s.name != "solver.h"]
    inputs = [s.name for s in sigs if s.causality == "input"]
    iu = SubElement(ms, "InitialUnknowns")
    for s in sorted((s for s in sigs if s.causality in ("output", "calculatedParameter")),
                    key=lambda s: index[s.name]):
        ins = [] if s.causality == "calculatedParameter" else \
            [index[n] for n in (inputs if s.init_inputs is None else s.init_inputs)]
        SubElement(iu, "Unknown", index=str(index[s.name]),
                   dependencies=" ".join(map(str, sorted(ins + pars))))
    return root


def step_rejection(store, model, t_fmu, current_time, step_size):
    """Why a doStep must be rejected (None if it may run): not initialized, flagged inputs,
    a non-positive step, or a current time that is not the FMU's time t_fmu [s]."""
    if model is None:
        return "the instance is not initialized"
    if store.bad:
        return "; ".join(store.bad.values())
    if not (step_size > 0 and math.isfinite(step_size)):
        return f"communicationStepSize = {step_size!r} (rule: positive)"
    if abs(current_time - t_fmu) > 1e-9 * max(1.0, abs(current_time)):
        return f"currentCommunicationPoint = {current_time!r}, FMU at t = {t_fmu!r}"
    return None


def preview(slave, model_cls, start) -> bool:
    """Initialization Mode: the initial outputs ``start(model, v)`` for the current values, into
    the store (the state is not kept: exitInitializationMode starts again from the latest
    values, which is cheap here). On a problem the last values stay and the reason is logged;
    nothing raises."""
    st = slave.store
    try:
        model = model_cls(st.v)
        why = "; ".join(st.bad.values()) or model.check()
        if not why:
            _, out = start(model, st.v)
            st.v.update(out)
    except Exception as e:  # noqa: BLE001 - never raise into the master
        why = f"{type(e).__name__}: {e}"
    if why:
        st.messages.append((Fmi2Status.error, f"initial outputs not computed: {why} (outputs "
                                              f"keep their last values)"))
    flush(slave, st)
    return not why


def initialize(slave, model_cls, start) -> None:
    """exitInitializationMode of a companion slave: build model_cls from the variable values
    and check it, then ``start(model, v) -> (state, outputs)``. Any problem is logged as an
    error and leaves the slave uninitialized (doStep then rejects); nothing raises."""
    st = slave.store
    try:
        slave.model = model_cls(st.v)
        why = "; ".join(st.bad.values()) or slave.model.check()
        if why:
            st.messages.append((Fmi2Status.error, f"initialization failed: {why}"))
            slave.model = None
        else:
            slave.x, out = start(slave.model, st.v)
            st.v.update(out)
            st.initialized = True
    except Exception as e:  # noqa: BLE001 - never raise into the master
        st.messages.append((Fmi2Status.error, f"initialization failed: {e}"))
        slave.model = None
    flush(slave, st)


class _DiscardTerminated(int):
    """do_step's "discard, no retry can succeed": 2 for the binary fixed at build time
    (fmu_gearbox.fmu.pythonfmu_patch: fmi2Discard with fmi2Terminated = true), false for
    pythonfmu's stock binary (fmi2Discard). The gearbox slave has the same value."""

    def __bool__(self):
        return False


DISCARD_TERMINATED = _DiscardTerminated(2)


def step(slave, current_time, step_size, advance):
    """doStep of a companion slave: reject (step_rejection) or ``advance(model, state, v, dt)
    -> (state, outputs)``; False (fmi2Discard) with a logged message on any problem, the state
    kept; DISCARD_TERMINATED when no retry can succeed (not initialized, or the same rejected
    step repeated with no value changed)."""
    st = slave.store
    why = step_rejection(st, slave.model, slave.x["t"] if slave.model is not None else None,
                         current_time, step_size)
    msg = f"doStep rejected: {why}"
    if not why:
        try:
            slave.x, out = advance(slave.model, slave.x, st.v, step_size)
            st.v.update(out)
            st.last_rejected = None
            return True
        except Exception as e:  # noqa: BLE001
            msg = f"doStep failed: {e}"
    st.messages.append((Fmi2Status.error, msg))
    flush(slave, st)
    key = (current_time, step_size, st.revision)
    stuck = slave.model is None or key == st.last_rejected
    st.last_rejected = key
    return DISCARD_TERMINATED if stuck else False


# Methods shared by the companion slaves (assigned in their class bodies, so each class keeps
# the plain ``class X(Fmi2Slave):`` form that pythonfmu's runtime looks for).
def get_fmu_state(slave):
    """Snapshot of a companion slave: its state dict x and its variable values."""
    return {"x": dict(slave.x) if slave.x else None, "v": dict(slave.store.v)}


def set_fmu_state(slave, state):
    """Restore a snapshot taken by get_fmu_state."""
    slave.x = dict(state["x"]) if state["x"] else None
    slave.store.v = dict(state["v"])
    slave.store.stale = True  # Initialization Mode: recompute on the next read
    slave.store.revision += 1
    if slave.model is not None:
        slave.model.v = slave.store.v


def to_xml(slave, model_options=dict()):
    """pythonfmu's model description completed by finish_xml (units, structure)."""
    from pythonfmu import Fmi2Slave
    return finish_xml(Fmi2Slave.to_xml(slave, model_options), slave.store)
