"""The FMU's contract with masters it was not written with (issue 18): outputs in
Initialization Mode, the terminated flag after a discard, an unprepared host environment, and
the contents of the FMU (documentation, types, units, the win64 binary)."""
from __future__ import annotations

import math
import sys
import xml.etree.ElementTree as ET
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from conftest import ROOT
from test_fmu import RATIO, W20, Instance

sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402


@pytest.fixture(scope="module")
def fmu_path(tmp_path_factory):
    return build_fmu.build(out=tmp_path_factory.mktemp("fmu") / "PlanetaryGearbox.fmu")


@pytest.fixture(scope="module")
def unzipped(fmu_path, tmp_path_factory):
    return extract(str(fmu_path), str(tmp_path_factory.mktemp("unz")))


@pytest.fixture(scope="module")
def companions(tmp_path_factory):
    from fmu_gearbox.drivetrain.system import build_companions
    return build_companions(tmp_path_factory.mktemp("companions"))


def model_description(fmu) -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def static_force(carrier_torque: float) -> float:
    """Static normal force of one sun-planet mesh of the reference stage by hand (README):
    F_n = T_s / (N r_bs cos beta_b), m_n 16 mm, alpha_n 20 deg, beta 7 deg, z_s 19, N = 3."""
    beta, an = math.radians(7.0), math.radians(20.0)
    at = math.atan(math.tan(an) / math.cos(beta))
    r_bs = 19 * 0.016 / math.cos(beta) / 2 * math.cos(at)
    beta_b = math.atan(math.tan(beta) * math.cos(at))
    return carrier_torque / RATIO / (3 * r_bs * math.cos(beta_b))


def enter_init(inst: Instance) -> None:
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()


# ------------------------------------------------------------------ 1. Initialization Mode

LOADS = ["carrier.tau", "sun.tau", "ring.tau", "sun.w", "carrier.w",
         "mesh.sp[1].F_n", "mesh.sp[2].F_n", "mesh.sp[3].F_n", "derived.ratio"]


def test_outputs_in_initialization_mode_are_the_initial_equilibrium(fmu_path, unzipped):
    """Default modes: carrier speed-driven, sun torque-driven. The rigid balance at rest
    acceleration makes the carrier carry -ratio * sun.tau_in; the sun turns ratio times as fast;
    the meshes carry the static force; the housing takes the difference."""
    inst = Instance(fmu_path, unzipped)
    enter_init(inst)
    for torque in (3e5, 1e5):  # a change of an input in Initialization Mode is taken
        inst.set(carrier__w_in=W20, sun__tau_in=-torque / RATIO)
        tc, ts, tr, ws, wc, f1, f2, f3, ratio = inst.get(*LOADS)
        assert ratio == pytest.approx(RATIO, rel=1e-14)
        assert tc == pytest.approx(torque, rel=1e-12)
        assert ts == pytest.approx(-torque / RATIO, rel=1e-12)
        assert tc + ts + tr == pytest.approx(0.0, abs=1e-6 * torque)
        assert (wc, ws) == (pytest.approx(W20, rel=1e-12), pytest.approx(RATIO * W20, rel=1e-12))
        # the three meshes together carry the sun torque (centrifugal terms: < 1e-4); the
        # planets' mesh phases differ, so each carries its share within 2 %
        assert f1 + f2 + f3 == pytest.approx(3 * static_force(torque), rel=1e-4)
        for f in (f1, f2, f3):
            assert f == pytest.approx(static_force(torque), rel=0.02)
    in_init = inst.get(*LOADS)
    inst.fmu.exitInitializationMode()
    assert inst.get(*LOADS) == in_init  # exit keeps exactly the solution read in init mode
    assert inst.step(1e-3) == 0
    inst.free()
    # a master that reads nothing in Initialization Mode gets the same initial state
    other = Instance(fmu_path, unzipped, "other")
    enter_init(other)
    other.set(carrier__w_in=W20, sun__tau_in=-1e5 / RATIO)
    other.fmu.exitInitializationMode()
    assert other.get(*LOADS) == in_init
    other.free()


def test_a_bad_value_in_initialization_mode_keeps_the_last_outputs(fmu_path, unzipped, capfd):
    inst = Instance(fmu_path, unzipped)
    enter_init(inst)
    inst.set(carrier__w_in=W20, sun__tau_in=-3e5 / RATIO)
    good = inst.get(*LOADS)
    inst.fmu.setInteger([inst.vr["gear.z_ring"]], [90])  # not assemblable with 19 and 34
    assert inst.get(*LOADS) == good  # status OK, the last values
    out = capfd.readouterr().out
    assert "initial outputs not computed" in out and "assembl" in out, out
    inst.fmu.setInteger([inst.vr["gear.z_ring"]], [89])
    inst.set(sun__tau_in=-1e5 / RATIO)
    assert inst.get("carrier.tau")[0] == pytest.approx(1e5, rel=1e-12)
    inst.fmu.exitInitializationMode()
    assert inst.step(1e-3) == 0
    inst.free()


def test_exit_initialization_solves_only_when_something_changed():
    """The adapter solves the equilibrium once per set of values: a read in Initialization
    Mode and the exit share it; a change after the read is solved again at exit."""
    from fmu_gearbox.config import load_raw
    from fmu_gearbox.fmu.adapter import GearboxAdapter, make_build_info
    info = make_build_info(load_raw(ROOT / "configs" / "wt_2p2MW_stage1.toml"))
    calls = []
    for change_after_read in (False, True):
        ad = GearboxAdapter(info)
        solve = ad._solve_initial
        ad._solve_initial = lambda: (calls.append(1), solve())[1]
        ad.set_value("sun.tau_in", -3e5 / RATIO)
        assert ad.prepare_initial()
        if change_after_read:
            ad.set_value("sun.tau_in", -1e5 / RATIO)
        assert ad.exit_initialization(), ad.messages
        assert ad.get_value("carrier.tau") == pytest.approx(1e5 if change_after_read else 3e5,
                                                            rel=1e-12)
    assert len(calls) == 3


def test_initial_unknowns_declare_their_input_dependencies(fmu_path):
    root = model_description(fmu_path)
    svs = list(root.find("ModelVariables"))
    idx = {sv.get("name"): str(i + 1) for i, sv in enumerate(svs)}
    name = {v: k for k, v in idx.items()}
    ms = root.find("ModelStructure")
    assert all(u.get("dependencies") == "" for u in ms.find("Outputs"))  # no feedthrough
    deps = {name[u.get("index")]: set(u.get("dependencies").split())
            for u in ms.find("InitialUnknowns")}
    inputs = {n for n in idx if n.endswith(("w_in", "tau_in"))}
    assert len(inputs) == 4
    assert {"carrier.w_in", "carrier.tau_in", "sun.w_in", "sun.tau_in"} == inputs
    ins = {k: {name[i] for i in v} & inputs for k, v in deps.items()}
    assert ins["carrier.tau"] == inputs and ins["mesh.sp[1].F_n"] == inputs
    assert ins["sun.w"] == ins["carrier.w"] == {"carrier.w_in", "sun.w_in"}
    assert ins["carrier.phi"] == set() and ins["derived.k_mean_sp"] == set()
    assert idx["gear.z_sun"] in deps["carrier.tau"] and idx["init.tau_twist"] in deps["sun.tau"]
    assert idx["solver.h"] not in deps["carrier.tau"]
    assert idx["init.phi_c"] not in deps["derived.ratio"]


def test_generator_and_rotor_outputs_in_initialization_mode(companions):
    """Generator at rated sun speed: rated torque, i.e. rated power / sun speed on the sun
    shaft; rotor: its output speed is the init.w set in Initialization Mode."""
    from fmu_gearbox.drivetrain.companions import wt_generator_fmu as G
    gen = Instance(companions["generator"], extract(str(companions["generator"])), "gen")
    enter_init(gen)
    assert gen.get("shaft.tau") == [0.0]  # at rest: below cut-in
    w_sun = G.W_RATED / G.RATIO_HS
    gen.set(sun__w=w_sun)
    tau = gen.get("shaft.tau")[0]
    assert tau == pytest.approx(-2.2e6 / w_sun, rel=1e-12)
    assert gen.fmu.getBoolean([gen.vr["ctrl.connected"]]) == [True]
    gen.fmu.exitInitializationMode()
    assert gen.get("shaft.tau")[0] == tau
    gen.free()
    rot = Instance(companions["rotor"], extract(str(companions["rotor"])), "rot")
    enter_init(rot)
    rot.set(init__w=1.5, shaft__tau=2e5)
    assert rot.get("rotor.w", "shaft.P") == [1.5, pytest.approx(3e5, rel=1e-15)]
    rot.fmu.exitInitializationMode()
    assert rot.get("rotor.w") == [1.5]
    rot.free()
    deps = {}
    root = model_description(companions["generator"])
    svs = [sv.get("name") for sv in root.find("ModelVariables")]
    for u in root.find("ModelStructure").find("InitialUnknowns"):
        deps[svs[int(u.get("index")) - 1]] = {svs[int(i) - 1]
                                              for i in u.get("dependencies").split()}
    assert "sun.w" in deps["shaft.tau"] and "sun.w" not in deps["gen.E"]


# ------------------------------------------------------------------ 5. after a discard

def terminated(inst: Instance) -> bool:
    from fmpy.fmi2 import fmi2Terminated
    return bool(inst.fmu.getBooleanStatus(fmi2Terminated))


def last_successful_time(inst: Instance) -> float:
    from fmpy.fmi2 import fmi2LastSuccessfulTime
    return inst.fmu.getRealStatus(fmi2LastSuccessfulTime)


OUTS = ["mesh.sp[1].F_n", "mesh.rp[2].F_n", "bearing.p[1].F_t", "carrier.tau", "sun.w",
        "carrier.phi"]


def test_a_discarded_step_is_not_terminated_and_a_retry_continues_identically(fmu_path,
                                                                              unzipped):
    from test_fmu import DEFAULT_START
    ref = Instance(fmu_path, unzipped, "ref")
    ref.init(start=DEFAULT_START)
    inst = Instance(fmu_path, unzipped, "bad")
    inst.init(start=DEFAULT_START)
    for k in range(6):
        assert ref.step(1e-3) == 0
        if k == 3:
            inst.set(carrier__w_in=float("nan"))
            assert inst.step(1e-3) == 2  # fmi2Discard
            assert not terminated(inst)  # the state is kept, a retry may succeed
            assert last_successful_time(inst) == pytest.approx(inst.t, abs=1e-15)
            inst.set(carrier__w_in=W20)  # the master corrects the input and retries
        assert inst.step(1e-3) == 0
        assert not terminated(inst)
    assert inst.get(*OUTS) == ref.get(*OUTS)  # as if the bad step had never been tried
    ref.free()
    inst.free()


def _step_at(inst: Instance, t: float, h: float) -> int:
    """doStep from communication point t (whatever the instance's time): status (0 = OK)."""
    from fmpy.fmi1 import FMICallException
    try:
        inst.fmu.doStep(t, h)
    except FMICallException as e:
        return e.status
    return 0


def test_repeating_a_rejected_step_unchanged_reports_terminated(fmu_path, unzipped):
    """fmpy.simulate_fmu retries a discarded step with the same time, step and inputs as long
    as fmi2Terminated is false: the FMU, deterministic, says so on the repeat, so such a master
    stops (truncated result) instead of looping forever; a changed retry is still accepted."""
    from test_fmu import DEFAULT_START
    inst = Instance(fmu_path, unzipped)
    inst.init(start=DEFAULT_START)
    assert inst.step(1e-3) == 0
    inst.set(carrier__w_in=float("inf"))
    assert inst.step(1e-3) == 2 and not terminated(inst)
    assert inst.step(1e-3) == 2 and terminated(inst)  # the same call again
    # the same values set again before the retry (fmpy's simulate_fmu applies its inputs before
    # every retry): still a repeat; before, every set counted as a change and fmpy looped
    inst.set(carrier__w_in=float("inf"))
    assert inst.step(1e-3) == 2 and terminated(inst)
    inst.set(carrier__w_in=W20)
    assert inst.step(1e-3) == 0
    # a step from the wrong time (an instance the master did not reset), retried with the
    # same inputs set again: terminated on the repeat, not an endless retry
    t_wrong = inst.t - 1e-3
    inst.set(carrier__w_in=W20)
    assert _step_at(inst, t_wrong, 1e-3) == 2 and not terminated(inst)
    inst.set(carrier__w_in=W20)
    assert _step_at(inst, t_wrong, 1e-3) == 2 and terminated(inst)
    inst.free()


def test_a_failed_initialization_discards_every_step_as_terminated(fmu_path, unzipped):
    inst = Instance(fmu_path, unzipped)
    inst.init(ints={"gear.z_ring": 90})
    assert inst.step(1e-3) == 2 and terminated(inst)
    inst.free()


def test_the_terminate_result_is_a_plain_discard_for_pythonfmus_stock_binary():
    """The stock binary (win64) reads do_step's result with PyObject_IsTrue."""
    from fmu_gearbox.drivetrain.companions import fmu_support
    from fmu_gearbox.fmu.slave.planetary_gearbox_fmu import DISCARD_TERMINATED
    for v in (DISCARD_TERMINATED, fmu_support.DISCARD_TERMINATED):
        assert not v and int(v) == 2 and (v >> 1) == 1


# ------------------------------------------------------------------ 3. unprepared host

def test_requirements_name_what_the_fmu_imports(fmu_path, tmp_path):
    """resources/requirements.txt lists exactly the pyproject dependencies a process imports
    to run the FMU (instantiate, initialize with a rebuilt model, step), and those the flexible
    ring's reduction imports (this FMU has a rigid ring)."""
    import subprocess
    import tomllib
    from fmu_gearbox.fmu import FLEX_RING_PACKAGES, RUNTIME_PACKAGES
    from fmu_gearbox.model import ring_rim
    flex = {name for name in FLEX_RING_PACKAGES
            if any(getattr(v, "__module__", "").split(".")[0] == name
                   for v in vars(ring_rim).values())}
    assert flex == set(FLEX_RING_PACKAGES), flex  # the rim's reduction uses each of them
    with zipfile.ZipFile(fmu_path) as z:
        req = z.read("resources/requirements.txt").decode()
    names = [line.split(">=")[0].split("==")[0] for line in req.splitlines()
             if line and not line.startswith("#")]
    assert tuple(names) == RUNTIME_PACKAGES
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    declared = {d.split(">")[0].split("=")[0].split("[")[0].lower() for d in deps}
    code = ("import sys, importlib.metadata as md\n"
            "from fmpy import extract, read_model_description\n"
            "from fmpy.fmi2 import FMU2Slave\n"
            "p = sys.argv[1]; m = read_model_description(p); d = extract(p)\n"
            "vr = {v.name: v.valueReference for v in m.modelVariables}\n"
            "before = set(sys.modules)\n"
            "f = FMU2Slave(guid=m.guid, unzipDirectory=d, "
            "modelIdentifier=m.coSimulation.modelIdentifier, instanceName='x')\n"
            "f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode()\n"
            "f.setReal([vr['gear.face_width_sun']], [0.3])\n"
            "f.exitInitializationMode(); f.doStep(0.0, 1e-3)\n"
            "pd = md.packages_distributions()\n"
            "new = {n.split('.')[0] for n in set(sys.modules) - before}\n"
            "print(' '.join(sorted({x.lower() for n in new for x in pd.get(n, [])})))\n")
    r = subprocess.run([sys.executable, "-c", code, str(fmu_path)], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-800:]
    used = set(r.stdout.split()) & declared
    assert used == set(RUNTIME_PACKAGES) - flex, (used, r.stdout)


def test_a_missing_package_is_reported_to_the_logger_and_stderr(fmu_path, tmp_path, capfd):
    """A copy of the FMU whose requirements name a package this Python lacks: instantiation
    succeeds (no NULL instance), the cause reaches the FMI logger and stderr, getters give
    NaN, every step is discarded as terminated."""
    d = Path(extract(str(fmu_path), str(tmp_path / "unz")))
    req = d / "resources" / "requirements.txt"
    req.write_text(req.read_text() + "nonexistent-fmu-gearbox-dep>=1.0\n")
    inst = Instance(fmu_path, str(d), "unprepared")
    inst.init()
    assert math.isnan(inst.get("carrier.tau")[0])
    assert inst.step(1e-3) == 2 and terminated(inst)
    inst.free()
    out = capfd.readouterr()
    # fmpy's default logger prints the FMI log to stdout; the FMU itself writes to stderr
    for text in (out.out, out.err):
        assert "cannot run in this Python" in text and "nonexistent-fmu-gearbox-dep>=1.0" in text
    assert "python -m fmu_gearbox env" in out.err


def test_a_c_master_in_a_python_without_numba_gets_the_message_and_no_crash(fmu_path,
                                                                           tmp_path):
    """The base interpreter of this venv (PYTHONHOME = sys.base_prefix, no PYTHONPATH) lacks
    numba: before, pythonfmu's binary gave the C master a NULL instance."""
    import os
    import shutil
    import subprocess
    from fmu_gearbox.fmu.host import libpython
    cc = shutil.which("cc") or shutil.which("gcc")
    lib = libpython()
    base_has_numba = subprocess.run(
        [str(Path(sys.base_prefix) / "bin" / "python3"), "-c", "import numba"],
        capture_output=True, env={"PATH": os.environ.get("PATH", "")}).returncode == 0
    if cc is None or lib is None or base_has_numba:
        pytest.skip(f"needs a C compiler ({cc}), a shared libpython ({lib}) and a base Python "
                    f"without numba (has numba: {base_has_numba})")
    exe = tmp_path / "c_master"
    subprocess.run([cc, "-O1", "-o", str(exe), str(ROOT / "tests" / "data" / "c_master.c"),
                    "-ldl"], check=True)
    d = Path(extract(str(fmu_path), str(tmp_path / "unz")))
    env = {"PATH": os.environ.get("PATH", ""), "LD_PRELOAD": str(lib),
           "PYTHONHOME": sys.base_prefix, "FMI_LOGGING_ON": "1"}
    r = subprocess.run([str(exe), str(d / "binaries" / "linux64" / "PlanetaryGearbox.so"),
                        read_model_description(str(fmu_path)).guid,
                        (d / "resources").as_uri(), "free"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr[-800:])  # discard, no crash
    assert "status 2" in r.stdout
    # the FMU's own stderr line, then the same through the FMI logger (the C master prints
    # the log to stderr), then at exitInitializationMode and each doStep
    assert "[PlanetaryGearbox] PlanetaryGearbox FMU cannot run in this Python" in r.stderr
    assert "missing numba" in r.stderr and "No module named 'numba'" in r.stderr
    assert r.stderr.count("doStep rejected: the FMU cannot run in this Python") == 10


def test_env_prints_the_lines_a_c_master_runs_with(fmu_path, tmp_path):
    """python -m fmu_gearbox env: the lines name this interpreter's libpython, base prefix and
    site-packages (where numba is), and a C master runs the FMU with exactly them."""
    import os
    import shlex
    import shutil
    import subprocess
    r = subprocess.run([sys.executable, "-m", "fmu_gearbox", "env"], capture_output=True,
                       text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr
    env = {}
    for line in r.stdout.splitlines():
        if line.startswith("export "):
            k, v = line[len("export "):].split("=", 1)
            env[k] = shlex.split(v)[0]
    assert set(env) == {"LD_PRELOAD", "PYTHONHOME", "PYTHONPATH"}
    assert Path(env["LD_PRELOAD"]).is_file() and "libpython3" in env["LD_PRELOAD"]
    assert env["PYTHONHOME"] == sys.base_prefix
    import numba
    assert str(Path(numba.__file__).parent.parent) in env["PYTHONPATH"].split(os.pathsep)
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to run the C master with these lines")
    exe = tmp_path / "c_master"
    subprocess.run([cc, "-O1", "-o", str(exe), str(ROOT / "tests" / "data" / "c_master.c"),
                    "-ldl"], check=True)
    d = Path(extract(str(fmu_path), str(tmp_path / "unz")))
    r = subprocess.run([str(exe), str(d / "binaries" / "linux64" / "PlanetaryGearbox.so"),
                        read_model_description(str(fmu_path)).guid,
                        (d / "resources").as_uri(), "free"], capture_output=True, text=True,
                       env={"PATH": os.environ.get("PATH", ""), **env}, timeout=300)
    assert r.returncode == 0 and "status 0" in r.stdout, (r.stdout, r.stderr[-800:])


# ------------------------------------------------------------------ 6. FMU contents

def test_license_and_copyright_in_the_model_description(fmu_path):
    import tomllib
    root = model_description(fmu_path)
    lic = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["license"]
    assert root.get("license").startswith(lic) and root.get("copyright")


def _references(image: bytes, sections, target_rva: int, image_base: int) -> list:
    """Places in a mapped PE image that refer to target_rva: a rel32 displacement (call, jmp,
    RIP-relative lea/mov) or an absolute 8-byte pointer."""
    import struct
    hits = []
    absolute = struct.pack("<Q", image_base + target_rva)
    for va, size in sections:
        data = image[va:va + size]
        hits += [va + i for i in range(len(data) - 4)
                 if va + i + 4 + struct.unpack_from("<i", data, i)[0] == target_rva]
        j = data.find(absolute)
        while j >= 0:
            hits.append(va + j)
            j = data.find(absolute, j + 1)
    return hits


def test_the_win64_dll_never_calls_the_exit_function(fmu_path):
    """pythonfmu_patch: the exit fix is not needed in the win64 DLL, because nothing in it
    calls finalizePythonInterpreter (its DllMain has internal linkage, so the CRT's default
    stub runs instead). The FMU ships that DLL unchanged."""
    pefile = pytest.importorskip("pefile", reason="pefile (test extra) reads the PE file")
    import pythonfmu
    shipped = (Path(pythonfmu.__file__).parent / "resources" / "binaries" / "win64"
               / "pythonfmu-export.dll").read_bytes()
    with zipfile.ZipFile(fmu_path) as z:
        assert z.read("binaries/win64/PlanetaryGearbox.dll") == shipped
    pe = pefile.PE(data=shipped)
    exports = {e.name.decode(): e.address for e in pe.DIRECTORY_ENTRY_EXPORT.symbols if e.name}
    image = pe.get_memory_mapped_image()
    sections = [(s.VirtualAddress, s.Misc_VirtualSize) for s in pe.sections]
    base = pe.OPTIONAL_HEADER.ImageBase
    assert _references(image, sections, exports["finalizePythonInterpreter"], base) == []
    # control: the scan finds a function that is called, the CRT's dllmain_dispatch, which
    # the entry point (_DllMainCRTStartup) ends with a jmp to
    import struct
    entry = pe.OPTIONAL_HEADER.AddressOfEntryPoint
    assert image[entry + 0x38] == 0xE9
    dispatch = entry + 0x3D + struct.unpack_from("<i", image, entry + 0x39)[0]
    assert entry + 0x39 in _references(image, sections, dispatch, base)


class _Html(HTMLParser):
    """Tables of the documentation: rows of cell texts per table class; every tag opened is
    closed (void elements aside), and the external references the page makes."""

    VOID = {"meta", "br", "hr", "img", "link", "input", "col", "wbr"}

    def __init__(self):
        super().__init__()
        self.stack, self.errors, self.external, self.ids = [], [], [], set()
        self.tables, self.text = [], []
        self._cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag not in self.VOID:
            self.stack.append(tag)
        for k in ("src", "href"):
            if k in a and not a[k].startswith("#"):
                self.external.append(a[k])
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "table":
            self.tables.append((a.get("class"), []))
        elif tag == "tr":
            self.tables[-1][1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:]}")
        else:
            self.stack.pop()
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][1][-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


def _documentation(fmu) -> _Html:
    with zipfile.ZipFile(fmu) as z:
        page = z.read("documentation/index.html").decode("utf-8")
    p = _Html()
    p.feed(page)
    p.close()
    return p


def test_the_documentation_lists_every_variable_once_with_its_unit(fmu_path):
    """documentation/index.html (FMI 2.0 2.3): valid HTML without external assets, one row per
    variable of the model description with its causality, type, unit, display unit, start,
    min and max as the XML says; the host requirements quote resources/requirements.txt."""
    doc = _documentation(fmu_path)
    assert doc.errors == [] and doc.stack == [] and doc.external == []
    rows = [r for cls, t in doc.tables if cls == "interface" for r in t[1:]]
    by_name = {}
    for r in rows:
        by_name.setdefault(r[0], []).append(r)
    root = model_description(fmu_path)
    svs = list(root.find("ModelVariables"))
    assert len(rows) == len(svs)
    for sv in svs:
        name = sv.get("name")
        assert len(by_name.get(name, [])) == 1, name
        _, causality, variability, typ, unit, display, start, lo, hi, desc = by_name[name][0]
        el = sv[0]
        assert (causality, variability) == (sv.get("causality", "local"), sv.get("variability")), name
        assert typ.split(" ")[0] == el.tag and desc == sv.get("description"), name
        assert unit == (el.get("unit") or "") and display == (el.get("displayUnit") or ""), name
        for cell, key in ((start, "start"), (lo, "min"), (hi, "max")):
            want = el.get(key)
            if want is None:
                assert cell == "", (name, key)
            elif el.tag == "Boolean":
                assert cell == want, (name, key)
            else:
                assert float(cell.split(" ")[0]) == float(want), (name, key, cell, want)
    text = " ".join(" ".join(doc.text).split())
    with zipfile.ZipFile(fmu_path) as z:
        req = z.read("resources/requirements.txt").decode()
    assert req.rstrip("\n") in "".join(doc.text)  # verbatim (a <pre>)
    for needed in ("python -m fmu_gearbox env", "LD_PRELOAD", "PYTHONHOME", "PYTHONPATH",
                   "Initialization Mode", "fmi2Terminated", root.get("license"),
                   root.get("copyright")):
        assert needed in text, needed
    assert {"interface", "units", "enumerations", "causality", "signs", "initialization",
            "discard", "host", "license"} <= doc.ids


def _bounded(root):
    """(name, kind, min text, max text, start text) of every variable with a min or max."""
    out = []
    for sv in root.find("ModelVariables"):
        el = sv[0]
        if el.get("min") is not None or el.get("max") is not None:
            out.append((sv.get("name"), el.tag, el.get("min"), el.get("max"), el.get("start")))
    return out


def test_declared_min_max_hold_for_the_defaults(fmu_path):
    root = model_description(fmu_path)
    bounded = _bounded(root)
    names = {b[0] for b in bounded}
    # the rules of the config and geometry validators that have an inclusive form
    assert {"gear.z_sun", "gear.z_planet", "gear.z_ring", "support.sun.kx", "bodies.sun.mass",
            "carrier.mode", "sun.mode", "mesh.model", "damping.ratio", "solver.hht_alpha",
            "gear.normal_pressure_angle", "material.poisson", "mesh.slices"} <= names
    assert "solver.h" not in names  # > 0 only: no honest inclusive bound, checked at runtime
    for name, kind, lo, hi, start in bounded:
        conv = float if kind == "Real" else int
        assert start is not None, name
        assert (lo is None or conv(lo) <= conv(start)) and (hi is None or conv(start) <= conv(hi)), name
    zmin = {b[0]: int(b[2]) for b in bounded if b[0].startswith("gear.z_")}
    # the geometry's rule: z_sun, z_planet >= 5 and z_ring >= z_planet + 3
    assert zmin == {"gear.z_sun": 5, "gear.z_planet": 5, "gear.z_ring": 8}


def test_a_value_outside_min_max_fails_initialization_naming_variable_value_and_rule(
        fmu_path, unzipped, capfd):
    """Each declared bound, just crossed: initialization fails with the variable, the value and
    the bound as the model description writes it, and steps are discarded as terminated."""
    root = model_description(fmu_path)
    cases, seen = [], {}
    for name, kind, lo, hi, _ in _bounded(root):
        for text, sign in ((lo, -1), (hi, +1)):
            # every distinct bound, on two variables each (the ~80 stiffnesses, masses, ...
            # bounded by 0 share one check), to keep the test short
            if text is None or seen.setdefault((kind, text, sign), 0) >= 2:
                continue
            seen[(kind, text, sign)] += 1
            if kind == "Real":
                b = float(text)
                cases.append((name, "real", b + sign * 0.01 * max(1.0, abs(b)), text))
            else:
                cases.append((name, "int", int(text) + sign, text))
    assert len(cases) > 20
    for name, kind, value, text in cases:
        inst = Instance(fmu_path, unzipped, "bounds")
        inst.init(start={name: value} if kind == "real" else None,
                  ints={name: value} if kind == "int" else None)
        assert inst.step(1e-3) == 2 and terminated(inst), name
        inst.free()
        out = capfd.readouterr().out
        assert f"parameter {name} = {value!r} (rule: " in out, (name, out[-400:])
        assert f"{text} <= {name}" in out or f"{name} <= {text}" in out, (name, out[-400:])


def test_the_flange_modes_are_an_enumeration(fmu_path):
    """TypeDefinitions FlangeMode (0 free, 1 speed, 2 torque), the two modes declare it and
    fmpy sets them by start value (fmi2SetInteger). A free sun carries no load: carrier.tau
    is 0 and the sun turns at the rigid ratio."""
    from fmpy import simulate_fmu
    md = read_model_description(str(fmu_path))
    types = {t.name: t for t in md.typeDefinitions}
    assert {int(i.value): i.name for i in types["FlangeMode"].items} == \
        {0: "free", 1: "speed", 2: "torque"}
    modes = [v for v in md.modelVariables if v.name in ("carrier.mode", "sun.mode")]
    assert [(v.type, v.declaredType.name, v.start) for v in modes] == \
        [("Enumeration", "FlangeMode", "1"), ("Enumeration", "FlangeMode", "2")]
    r = simulate_fmu(str(fmu_path), stop_time=0.02, output_interval=1e-3,
                     start_values={"sun.mode": 0, "carrier.w_in": W20, "init.carrier_w": W20,
                                   "sun.tau_in": -1e5},
                     output=["carrier.tau", "carrier.w", "sun.w"])
    assert r["time"][-1] == pytest.approx(0.02)
    assert list(r["carrier.tau"]) == [0.0] * len(r)
    assert r["sun.w"][-1] == pytest.approx(RATIO * W20, rel=1e-9)


def test_display_units_follow_the_fmi_definition(fmu_path):
    """FMI 2.0 DisplayUnit: display value = factor * SI value + offset. 1 rad/s = 9.5493 rpm,
    1 N = 0.001 kN, 1 N m = 0.001 kN m, 1 rad = 57.296 deg, 1 m = 1000 mm. fmpy converts a
    start value given in rpm with them."""
    from fmpy import simulate_fmu
    md = read_model_description(str(fmu_path))
    got = {(u.name, d.name): (d.factor, d.offset) for u in md.unitDefinitions
           for d in u.displayUnits}
    want = {("rad/s", "rpm"): 9.5493, ("N", "kN"): 1e-3, ("N.m", "kN.m"): 1e-3,
            ("rad", "deg"): 57.2958, ("m", "mm"): 1e3}
    assert set(got) == set(want)
    for k, f in want.items():
        assert got[k][0] == pytest.approx(f, rel=1e-5) and got[k][1] == 0.0, k
    root = model_description(fmu_path)
    shown = {u: d for (u, d) in want}
    for sv in root.find("ModelVariables"):
        real = sv.find("Real")
        if real is not None:
            assert real.get("displayUnit") == shown.get(real.get("unit")), sv.get("name")
    r = simulate_fmu(str(fmu_path), stop_time=0.002, output_interval=1e-3,
                     start_values={"carrier.w_in": (20.0, "rpm"),
                                   "init.carrier_w": (20.0, "rpm")},
                     output=["carrier.w"])
    assert r["carrier.w"][-1] == pytest.approx(20.0 * 2 * math.pi / 60.0, rel=1e-12)



_RUN_FMUS = """
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
out, insts = {}, []
for i, p in enumerate(sys.argv[1:]):
    md = read_model_description(p)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(p), instanceName=f"gb{i}",
                  modelIdentifier=md.coSimulation.modelIdentifier)
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([vr["carrier.w_in"], vr["sun.tau_in"]], [2.0, -100.0])
    f.exitInitializationMode()
    insts.append((p, f, vr))
for k in range(100):  # 0.1 s, the instances stepped in turn
    for p, f, vr in insts:
        f.doStep(k * 1e-3, 1e-3)
for p, f, vr in insts:
    out[p] = f.getReal([vr[n] for n in ("derived.ratio", "carrier.tau", "carrier.phi")])
    f.terminate()
    f.freeInstance()
print(json.dumps(out))
"""


@pytest.mark.slow
def test_two_gearbox_fmus_of_different_sources_run_their_own_models_in_one_process(
        fmu_path, tmp_path):
    """build_fmu names the slave module per source version: pythonfmu imports it by name, so
    two FMUs from different sources with one name would share the first one's module (a
    segfault in fmi2Instantiate, or the first one's class). A copy of the project with a
    changed slave file builds a second FMU for another gear set; in one process, in both
    orders, each runs its own model (ratio 1 + z_r/z_s from its config) and its own slave
    class (the other one starts at a carrier angle of 0.25 rad) exactly as alone."""
    import json
    import os
    import shutil
    import subprocess
    src = tmp_path / "other"
    src.mkdir()
    shutil.copytree(ROOT / "fmu_gearbox", src / "fmu_gearbox",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "configs", src / "configs")
    for f in ("build_fmu.py", "pyproject.toml"):
        shutil.copy(ROOT / f, src / f)
    # the other version's slave starts at another carrier angle: shows which class runs
    slave = src / "fmu_gearbox" / "fmu" / "slave" / "planetary_gearbox_fmu.py"
    code = slave.read_text()
    assert code.count("        self.ad = GearboxAdapter(info)\n") == 1
    slave.write_text(code.replace("        self.ad = GearboxAdapter(info)\n",
                                  "        self.ad = GearboxAdapter(info)\n"
                                  "        self.ad.par['init.phi_c'] = 0.25\n"))
    other = tmp_path / "Other.fmu"
    env = {**os.environ, "PYTHONPATH": str(src)}
    subprocess.run([sys.executable, str(src / "build_fmu.py"), "--config",
                    str(src / "configs" / "seed000_14_28_70_helical.toml"), "-o", str(other)],
                   check=True, cwd=src, env=env, capture_output=True, timeout=900)
    names = []
    for fmu in (fmu_path, other):
        with zipfile.ZipFile(fmu) as z:
            names.append(z.read("resources/slavemodule.txt").decode().strip())
    assert names[0] != names[1] and all(n.startswith("planetary_gearbox_fmu_") for n in names)

    def run(*fmus):
        r = subprocess.run([sys.executable, "-c", _RUN_FMUS, *map(str, fmus)],
                           capture_output=True, text=True, timeout=600, cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-800:]
        return json.loads(r.stdout.splitlines()[-1])

    a, b = str(fmu_path), str(other)
    alone = {**run(a), **run(b)}
    assert alone[a][0] == pytest.approx(1 + 89 / 19, rel=1e-12)  # wt_2p2MW_stage1
    assert alone[b][0] == pytest.approx(1 + 70 / 14, rel=1e-12)  # seed000 14-28-70
    # loaded: carrier torque near the static -ratio * sun torque (100 N m on the sun)
    for p in (a, b):
        assert alone[p][1] == pytest.approx(100.0 * alone[p][0], rel=0.05), p
    assert alone[a][2] == pytest.approx(0.2, rel=1e-3)  # 2 rad/s for 0.1 s
    assert alone[b][2] == pytest.approx(0.25 + 0.2, rel=1e-3)
    assert run(a, b) == alone
    assert run(b, a) == alone
