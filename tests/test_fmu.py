"""The FMU through fmpy: compliance, equality with the direct solver, state, bad input,
instances, sub-stepping (issue 4)."""
from __future__ import annotations

import math
import os
import resource
import shutil
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import ROOT, model_from, ref_raw
from fmu_gearbox.sim.solver import FlangeInputs, Simulator

sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402

W20 = 20 * 2 * math.pi / 60
RATIO = 1 + 89 / 19


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu") / "PlanetaryGearbox.fmu"
    return build_fmu.build(out=out)


@pytest.fixture(scope="session")
def unzipped(fmu_path, tmp_path_factory):
    return extract(str(fmu_path), str(tmp_path_factory.mktemp("unz")))


_CALLBACKS = []  # every logger handed to fmpy's proxy stays alive (see Instance)


def _callbacks():
    """fmpy's logger proxy (fmpy/logging) forwards to one process-global function pointer,
    set by the last addLoggerProxy call: after fmpy.simulate_fmu(logger=...) returns, that is
    a freed ctypes trampoline, and the next FMU message through fmpy's default callbacks
    crashes the process (SIGILL in logMessage, seen after the harness's runs). Each instance
    gets callbacks of its own, registered again and kept alive."""
    from ctypes import byref
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, printLogMessage)
    from fmpy import calloc, free
    from fmpy.logging import addLoggerProxy
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(printLogMessage)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    _CALLBACKS.append(cb)
    return cb


class Instance:
    """Low-level FMU2Slave with a message log, value references by name."""

    def __init__(self, fmu_path, unzipped, name="gb"):
        self.md = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=True, callbacks=_callbacks())
        self.fmu.fmi2SetDebugLogging(self.fmu.component, True, 0, None)
        self.t = 0.0

    def set(self, **kw):
        names = [k.replace("__", ".") for k in kw]
        self.fmu.setReal([self.vr[n] for n in names], list(kw.values()))

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def init(self, start=None, ints=None):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        if ints:
            self.fmu.setInteger([self.vr[k] for k in ints], list(ints.values()))
        if start:
            self.fmu.setReal([self.vr[k] for k in start], list(start.values()))
        self.fmu.exitInitializationMode()

    def step(self, h):
        try:
            self.fmu.doStep(self.t, h)
        except FMICallException as e:
            return e.status
        self.t += h
        return 0

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


DEFAULT_START = {"carrier.w_in": W20, "sun.tau_in": -3e5 / RATIO, "sun.J_ext": 20.0}


def test_fmpy_validate_is_clean(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_model_description_units_descriptions_structure(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    svs = list(root.find("ModelVariables"))
    for sv in svs:
        assert sv.get("description"), sv.get("name")
        real = sv.find("Real")
        if real is not None:
            assert real.get("unit") in units, sv.get("name")
    names = [sv.get("name") for sv in svs]
    for required in ("carrier.w_in", "carrier.tau_in", "sun.w_in", "sun.tau_in", "carrier.mode",
                     "sun.mode", "solver.h", "carrier.w", "carrier.tau", "sun.w", "sun.tau",
                     "ring.tau", "mesh.sp[3].F_n", "mesh.rp[1].dte", "mesh.rp[2].k",
                     "bearing.p[2].M_t", "bearing.s.F_x", "bearing.c.M_y", "ring.F_a",
                     "kpi.K_gamma", "derived.x_sun", "derived.alpha_wt_rp"):
        assert required in names
    ms = root.find("ModelStructure")
    outs = ms.find("Outputs")
    assert len(outs) == sum(sv.get("causality") == "output" for sv in svs)
    assert all(u.get("dependencies") == "" for u in outs)  # no direct feedthrough
    iu = [int(u.get("index")) for u in ms.find("InitialUnknowns")]
    assert iu == sorted(iu)
    assert len(iu) == sum(sv.get("causality") in ("output", "calculatedParameter") for sv in svs)
    cs = root.find("CoSimulation")
    assert cs.get("canGetAndSetFMUstate") == "true"
    assert cs.get("canSerializeFMUstate") == "true"
    assert cs.get("canInterpolateInputs") == "false"
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"
    de = root.find("DefaultExperiment")
    assert float(de.get("stopTime")) > 0
    modes = {sv.get("name"): sv for sv in svs}
    assert modes["carrier.mode"].find("Enumeration").get("start") == "1"
    assert modes["sun.mode"].find("Enumeration").get("start") == "2"
    assert modes["solver.h"].get("variability") == "tunable"
    assert modes["gear.n_planets"].get("variability") == "constant"


def trapezoid_inputs(times):
    w = W20 * np.clip(np.minimum(times / 0.04, (0.4 - times) / 0.04), 0.0, 1.0)
    return w


def test_trapezoid_through_fmu_equals_direct_solver(fmu_path, unzipped):
    inst = Instance(fmu_path, unzipped)
    inst.init(start={"sun.J_ext": 20.0, "init.sun_tau": -3e5 / RATIO})
    raw = ref_raw()
    raw["flanges"]["sun"]["external_inertia"] = 20.0
    sim = Simulator(model_from(raw))
    names = ["mesh.sp[1].F_n", "mesh.rp[2].F_n", "bearing.p[3].F_t", "carrier.tau", "sun.w"]
    idx = [sim.names.index(n) for n in names]
    sim.initialize(0.0, FlangeInputs(sun_tau=-3e5 / RATIO))
    h = 1e-3
    worst = 0.0
    t = 0.0
    for i in range(100):
        w = float(trapezoid_inputs(np.array([t]))[0])
        inst.set(carrier__w_in=w, sun__tau_in=-3e5 / RATIO)
        assert inst.step(h) == 0
        t = t + h  # the same time arithmetic as the master and the FMU
        y = sim.advance(t, FlangeInputs(carrier_w=w, sun_tau=-3e5 / RATIO))
        a = np.array(inst.get(*names))
        worst = max(worst, np.max(np.abs(a - y[idx]) / np.maximum(1.0, np.abs(y[idx]))))
    assert worst == 0.0  # bit-identical: the FMU adds no arithmetic of its own
    inst.free()


def test_state_get_set_is_bit_identical_and_serializes(fmu_path, unzipped):
    a = Instance(fmu_path, unzipped, "a")
    a.init(start=DEFAULT_START)
    for _ in range(20):
        assert a.step(1e-3) == 0
    outs = ["mesh.sp[1].F_n", "bearing.p[2].F_r", "sun.w", "kpi.K_gamma", "mesh.rp[3].dte"]
    s = a.fmu.getFMUstate()
    blob = a.fmu.serializeFMUstate(s)
    t0 = a.t
    for _ in range(10):
        a.step(1e-3)
    y1 = a.get(*outs)
    a.fmu.setFMUstate(s)
    a.t = t0
    for _ in range(10):
        a.step(1e-3)
    assert a.get(*outs) == y1  # bit-identical
    # a fresh instance continues identically from the serialized state
    b = Instance(fmu_path, unzipped, "b")
    b.init(start=DEFAULT_START)
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
    b.t = t0
    for _ in range(10):
        b.step(1e-3)
    assert b.get(*outs) == y1
    a.fmu.freeFMUstate(s)
    a.free()
    b.free()


def test_bad_inputs_give_status_and_message_and_keep_the_state(fmu_path, unzipped, capfd):
    inst = Instance(fmu_path, unzipped)
    inst.init(start=DEFAULT_START)
    assert inst.step(1e-3) == 0
    ref = inst.get("mesh.sp[1].F_n", "carrier.phi")
    for bad in (float("nan"), float("inf")):
        inst.set(carrier__w_in=bad)
        assert inst.step(1e-3) == 2  # fmi2Discard
        assert inst.get("mesh.sp[1].F_n", "carrier.phi") == ref
    out = capfd.readouterr().out
    assert "carrier.w_in = nan" in out and "rule: finite" in out
    inst.set(carrier__w_in=W20)
    assert inst.step(1e-3) == 0  # the next valid call works
    # non-positive step
    for h in (0.0, -1e-3):
        with pytest.raises(FMICallException):
            inst.fmu.doStep(inst.t, h)
    assert "communicationStepSize" in capfd.readouterr().out
    # a current time that is not the FMU's time
    with pytest.raises(FMICallException):
        inst.fmu.doStep(inst.t + 0.5, 1e-3)
    assert "currentCommunicationPoint" in capfd.readouterr().out
    assert inst.step(1e-3) == 0
    inst.free()


@pytest.mark.parametrize("setting,expect", [
    ({"int": {"gear.z_ring": 90}}, "assembl"),
    ({"real": {"support.sun.kx": -1.0}}, "support.sun.kx = -1.0 (rule: 0.0 <= support.sun.kx)"),
    ({"int": {"carrier.mode": 7}}, "carrier.mode = 7"),
    ({"real": {"gear.normal_module": float("nan")}}, "gear.normal_module = nan"),
])
def test_bad_parameters_are_reported_and_never_crash(fmu_path, unzipped, capfd, setting, expect):
    inst = Instance(fmu_path, unzipped)
    inst.init(start=setting.get("real"), ints=setting.get("int"))
    assert inst.step(1e-3) == 2  # discard: not initialized
    out = capfd.readouterr().out
    assert expect in out, out
    inst.free()


def test_solver_failure_rolls_back_the_step(fmu_path, unzipped, capfd):
    inst = Instance(fmu_path, unzipped)
    inst.init(start=DEFAULT_START, ints={"solver.max_iterations": 1})
    y0 = inst.get("mesh.sp[1].F_n", "carrier.phi")
    assert inst.step(1e-3) == 2
    assert "did not converge" in capfd.readouterr().out
    assert inst.get("mesh.sp[1].F_n", "carrier.phi") == y0
    inst.free()


def test_two_instances_are_independent_and_instantiation_does_not_leak(fmu_path, unzipped):
    a = Instance(fmu_path, unzipped, "a")
    b = Instance(fmu_path, unzipped, "b")
    a.init(start=DEFAULT_START)
    b.init(start={**DEFAULT_START, "sun.tau_in": -1e5 / RATIO})
    for _ in range(5):
        a.step(1e-3)
        b.step(1e-3)
    fa, fb = a.get("carrier.tau")[0], b.get("carrier.tau")[0]
    assert fa == pytest.approx(3e5, rel=0.02) and fb == pytest.approx(1e5, rel=0.02)
    a.free()
    b.free()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for i in range(100):
        c = Instance(fmu_path, unzipped, f"c{i}")
        c.init(start=DEFAULT_START)
        c.step(1e-3)
        c.free()
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0) / 1024
    assert grown_mb < 100


def _run_trapezoid(fmu_path, step):
    times = np.arange(0.0, 0.4 + 1e-9, 1e-4)
    w = trapezoid_inputs(times)
    inp = np.array(list(zip(times, w, RATIO * w)),
                   dtype=[("time", float), ("carrier.w_in", float), ("sun.w_in", float)])
    return simulate_fmu(str(fmu_path), stop_time=0.4, output_interval=step, input=inp,
                        start_values={"carrier.mode": 1, "sun.mode": 1, "init.tau_twist": 3e5},
                        output=["mesh.sp[1].F_n", "mesh.rp[1].F_n", "bearing.p[1].F_t"])


def test_communication_step_does_not_matter_beyond_1_percent(fmu_path):
    r1 = _run_trapezoid(fmu_path, 1e-3)
    r2 = _run_trapezoid(fmu_path, 5e-4)
    assert r1["time"][-1] == pytest.approx(0.4) and r2["time"][-1] == pytest.approx(0.4)
    for c in ("mesh.sp[1].F_n", "mesh.rp[1].F_n", "bearing.p[1].F_t"):
        assert r1[c].max() == pytest.approx(r2[c].max(), rel=1e-2)


def test_variable_communication_steps(fmu_path, unzipped):
    inst = Instance(fmu_path, unzipped)
    inst.init(start=DEFAULT_START)
    rng = np.random.default_rng(1)
    for h in rng.uniform(2e-4, 3e-3, 60):
        assert inst.step(float(h)) == 0
    assert inst.get("carrier.phi")[0] == pytest.approx(W20 * inst.t, rel=1e-3)
    inst.free()


_NO_FREE = ("from fmpy import extract, read_model_description\n"
            "from fmpy.fmi2 import FMU2Slave\n"
            "import sys; p = sys.argv[1]\n"
            "md = read_model_description(p); d = extract(p)\n"
            "f = FMU2Slave(guid=md.guid, unzipDirectory=d, "
            "modelIdentifier=md.coSimulation.modelIdentifier, instanceName='x')\n"
            "f.instantiate()\n")


def test_a_master_that_never_frees_the_instance_exits_cleanly(fmu_path):
    """Regression: the host process aborted at exit ("corrupted double-linked list", found in
    libgfortran's fini) in 0-100 % of the runs, with or without fmi2FreeInstance: pythonfmu
    0.7.0's binary writes into its freed interpreter holder at exit (fmu_gearbox.fmu.pythonfmu_patch;
    the slow test below shows it deterministically under valgrind)."""
    import subprocess
    code = _NO_FREE + ("f.setupExperiment(startTime=0.0)\n"
                       "f.enterInitializationMode(); f.exitInitializationMode()\n"
                       "f.doStep(0.0, 1e-3)\n")
    for _ in range(3):
        r = subprocess.run([sys.executable, "-c", code, str(fmu_path)], capture_output=True,
                           text=True)
        assert r.returncode == 0, r.stderr[-500:]


def test_the_fmu_binary_is_pythonfmus_with_only_the_known_sites_changed(fmu_path):
    """pythonfmu_patch: the exit destructor returns at once, the discard path takes do_step's
    result as an integer; nothing else differs from pythonfmu's binary."""
    import pythonfmu
    from fmu_gearbox.fmu.pythonfmu_patch import ENDBR64, RET, patched, symbol_file_offset
    with zipfile.ZipFile(fmu_path) as z:
        ours = z.read("binaries/linux64/PlanetaryGearbox.so")
    shipped = (Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64"
               / "libpythonfmu-export.so").read_bytes()
    off = symbol_file_offset(ours)
    assert ours[off:off + 5] == ENDBR64 + RET
    assert len(ours) == len(shipped)
    diff = [i for i in range(len(ours)) if ours[i] != shipped[i]]
    step = symbol_file_offset(ours, "fmi2DoStep")
    lam = symbol_file_offset(ours, "_ZNSt17_Function_handlerIFv16PyGILState_STATEEZN15PySlave"
                                   "Instance4StepEddEUlS0_E_E9_M_invokeERKSt9_Any_dataOS0_")
    assert off + 4 in diff
    # every changed byte is in one of the four patched ranges
    ranges = [(off + 4, 1), (lam + 0x5D, 4), (lam + 0x61, 12), (step + 0x34, 22)]
    assert all(any(a <= i < a + n for a, n in ranges) for i in diff), [hex(i) for i in diff]
    # the discard path now reads: cmp $1,%al; je ok; ...; shr %al; mov %al,0x8(%rbx)
    assert ours[step + 0x34:step + 0x36] == bytes.fromhex("3c01")
    assert bytes.fromhex("d0e8884308") in ours[step + 0x34:step + 0x34 + 22]
    assert patched(ours) == (ours, "exit: already patched; discard: already patched")
    again, note = patched(shipped)
    assert again == ours and note.count("patched at") == 2
    # bytes we do not know are left alone
    odd = shipped[:off + 4] + b"\x90" + shipped[off + 5:]
    new, note = patched(odd, ("exit",))
    assert new == odd and note.startswith("exit: left alone")


@pytest.mark.parametrize("free", [False, True], ids=["no-free", "free"])
def test_a_c_master_runs_the_fmu_and_exits_cleanly(fmu_path, tmp_path, free):
    """README's non-Python masters: a C program dlopens the binary with libpython preloaded.
    Before the exit fix it aborted at every exit ("free(): corrupted unsorted chunks")."""
    import subprocess
    import sysconfig
    cc = shutil.which("cc") or shutil.which("gcc")
    libpython = Path(sysconfig.get_config_var("LIBDIR") or "") / (
        sysconfig.get_config_var("INSTSONAME") or "")
    if cc is None or not libpython.is_file():
        pytest.skip(f"needs a C compiler ({cc}) and a shared libpython ({libpython})")
    exe = tmp_path / "c_master"
    subprocess.run([cc, "-O1", "-o", str(exe), str(ROOT / "tests" / "data" / "c_master.c"),
                    "-ldl"], check=True)
    d = Path(extract(str(fmu_path), str(tmp_path / "unz")))
    guid = read_model_description(str(fmu_path)).guid
    import site
    env = {**os.environ, "LD_PRELOAD": str(libpython), "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": os.pathsep.join(site.getsitepackages())}
    args = [str(exe), str(d / "binaries" / "linux64" / "PlanetaryGearbox.so"), guid,
            (d / "resources").as_uri()] + (["free"] if free else [])
    r = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, (r.stdout + r.stderr)[-800:]
    assert "status 0" in r.stdout


@pytest.mark.slow
def test_no_use_after_free_at_exit_under_valgrind(fmu_path):
    """valgrind reports pythonfmu's finalizePythonInterpreter reading freed memory at exit
    unless the build neutralised it (checked: it does on a build without the fix)."""
    import subprocess
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind not installed")
    log = Path(fmu_path).with_suffix(".valgrind.txt")
    r = subprocess.run(["valgrind", f"--log-file={log}", sys.executable, "-c", _NO_FREE,
                        str(fmu_path)], capture_output=True, text=True,
                       env={**os.environ, "PYTHONMALLOC": "malloc"}, timeout=1200)
    assert r.returncode == 0, r.stderr[-500:]
    text = log.read_text()
    assert "ERROR SUMMARY" in text
    assert "finalizePythonInterpreter" not in text


def test_interface_mismatch_is_refused_with_a_message():
    from fmu_gearbox.fmu.adapter import GearboxAdapter, make_build_info
    from fmu_gearbox.config import load_raw
    info = make_build_info(load_raw(ROOT / "configs" / "wt_2p2MW_stage1.toml"))
    assert GearboxAdapter(info).failed is None
    info["interface"] = "0123456789abcdef"
    ad = GearboxAdapter(info)
    assert not ad.exit_initialization()
    assert "interface mismatch" in ad.messages[-1][1]
    assert not ad.do_step(0.0, 1e-3)


_BUILD_AFTER_LOAD = r"""
import sys, zipfile
from pathlib import Path
sys.path.insert(0, sys.argv[3])
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
f = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="a")
f.instantiate()
import pythonfmu
assert "resources" in Path(pythonfmu.__file__).parts, pythonfmu.__file__  # the FMU's copy
import build_fmu
out = build_fmu.build(out=Path(sys.argv[2]))
with zipfile.ZipFile(out) as z:
    names = z.namelist()
print(" ".join(n for n in names if n.startswith("binaries/")))
"""


def test_a_build_in_a_process_that_loaded_an_fmu_has_its_binaries(fmu_path, tmp_path):
    """Regression: once an FMU of ours is instantiated in a process, ``import pythonfmu`` there is
    the copy in that FMU's resources (no binaries), and an FMU built afterwards in the same
    process (a sweep worker whose next case needs another config's FMU, a test session) came
    out without any binary, stamped as current; libcosim segfaulted loading it. The builder
    now takes the installed distribution's binaries."""
    import subprocess
    r = subprocess.run([sys.executable, "-c", _BUILD_AFTER_LOAD, str(fmu_path),
                        str(tmp_path / "again.fmu"), str(ROOT)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-1500:]
    got = set(r.stdout.split())
    assert {"binaries/linux64/PlanetaryGearbox.so", "binaries/win64/PlanetaryGearbox.dll"} <= got
