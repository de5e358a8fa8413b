"""An FMU loaded once per process for many runs (sweeps, campaigns, test suites): what
``fmpy.simulate_fmu`` would redo for every run is done once and kept.

A fresh ``simulate_fmu(path.fmu)`` reads and parses the model description, unzips the FMU into a
new temporary directory, loads that copy of the binary, instantiates (pythonfmu constructs the
slave object), and at the end frees the instance, unloads the binary and deletes the directory.
Here, per FMU file and process:

* the model description is read, and checked against this package's variable table
  (:func:`fmu_gearbox.studies.harness.check_interface`), once;
* the FMU is extracted once, into one temporary directory, deleted at interpreter exit;
* an instance that finished a run is kept and reused through ``fmi2Reset``, which in
  pythonfmu 0.7.0's binary drops the Python slave object and constructs a new one with the
  instantiation's arguments (``PySlaveInstance::Reset``: ``PyObject_Call`` of the slave class
  with ``instance_name``, ``resources``, ``visible`` and ``logger``, then ``_get_log_queue``;
  read from the disassembly of libpythonfmu-export.so), so no parameter, input or state of
  the previous run survives into the next. The reset is done when the instance is taken for
  the next run, so that its log messages go to that run. An instance whose reset fails is
  freed and replaced by a fresh one.

The key of an FMU is its resolved path with the file's inode, size and modification time, so a
rebuilt FMU (``ensure_fmu`` replaces the file) is loaded anew; the previous one's idle
instances are freed.

Log messages: fmpy's native logger proxy (fmpy/logging, ``addLoggerProxy``) formats the FMU's
variadic messages and forwards them to ONE process-wide target. Instances made here log to one
dispatcher kept alive for the whole process (:func:`_dispatch`), which hands each message to
the sink of the run active on the calling thread (:func:`log_to`), or prints it as fmpy's
default logger does when no run is active.
"""
from __future__ import annotations

import atexit
import shutil
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

IDLE_MAX = 2  # idle instances kept per FMU (one per thread that runs cases concurrently)

_LOCK = threading.Lock()
_LOADED: dict[str, "LoadedFMU"] = {}  # resolved path -> the FMU as loaded now
_SINK = threading.local()  # .messages: callable(status, message) of the run on this thread
_CALLBACK = []  # the dispatcher as a C callback, alive for the whole process


@dataclass
class LoadedFMU:
    """One FMU file prepared for repeated runs in this process."""

    path: Path
    key: tuple  # (inode, size, mtime_ns) of the file when it was loaded
    md: object  # fmpy ModelDescription
    unzipdir: str  # the extracted FMU (binary, resources, modelDescription.xml)
    units: dict[str, str]  # Real variable -> unit ("1" if none)
    outputs: list[str]  # output variables in model-description order
    idle: list = field(default_factory=list)  # FMU2Slave instances after a finished run


def _file_key(path: Path) -> tuple:
    st = path.stat()
    return (st.st_ino, st.st_size, st.st_mtime_ns)


def load(fmu: Path | str, check: Callable | None = None) -> LoadedFMU:
    """The FMU at ``fmu`` as loaded in this process (read, checked with ``check(fmu, md)``
    and extracted on first use or after the file changed). Raises what reading, ``check`` or
    extraction raise; nothing is kept then."""
    from fmpy import extract, read_model_description

    path = Path(fmu).resolve()
    key = _file_key(path)
    with _LOCK:
        lf = _LOADED.get(str(path))
        if lf is not None and lf.key == key:
            return lf
    md = read_model_description(str(path))
    if check is not None:
        check(path, md)
    unzipdir = extract(str(path))
    lf = LoadedFMU(path, key, md, str(unzipdir),
                   {v.name: (v.unit or "1") for v in md.modelVariables if v.type == "Real"},
                   [v.name for v in md.modelVariables if v.causality == "output"])
    with _LOCK:
        old = _LOADED.get(str(path))
        if old is not None and old.key == key:  # another thread loaded it meanwhile
            shutil.rmtree(unzipdir, ignore_errors=True)
            return old
        _LOADED[str(path)] = lf
    if old is not None:
        _discard(old)
    return lf


def _discard(lf: LoadedFMU) -> None:
    """Free the idle instances of an FMU that is no longer current (its directory goes at
    exit: an instance of it may still be running on another thread)."""
    with _LOCK:
        idle, lf.idle = lf.idle, []
    for inst in idle:
        _free(inst)
    atexit.register(shutil.rmtree, lf.unzipdir, True)


def _free(inst) -> None:
    try:
        inst.freeInstance()
    except Exception:  # noqa: BLE001 - an instance that cannot be freed is only dropped
        pass


def _dispatch(_env, _inst, status, _cat, msg) -> None:
    """The FMU logger of instances made here: the message to the sink of the run on this
    thread, else printed like fmpy's default logger (printLogMessage)."""
    sink = getattr(_SINK, "messages", None)
    if sink is not None:
        sink(status, msg)
        return
    from fmpy.fmi1 import printLogMessage
    printLogMessage(_env, _inst, status, _cat, msg)


def _callbacks():
    """fmi2CallbackFunctions to the dispatcher, through fmpy's logger proxy (which formats
    the variadic message); the proxy's one process-wide target becomes the dispatcher."""
    from ctypes import byref

    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    if not _CALLBACK:
        _CALLBACK.append(fmi2CallbackLoggerTYPE(_dispatch))
    cb = fmi2CallbackFunctions()
    cb.logger = _CALLBACK[0]
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))  # cb.logger is the proxy now, its target the dispatcher
    return cb


@contextmanager
def log_to(sink: Callable[[int, object], None]):
    """Messages of instances made here, logged on this thread inside the block, go to
    ``sink(status, message)``. Points fmpy's proxy at the dispatcher on entry (another
    simulate_fmu(logger=...) may have moved it)."""
    _callbacks()
    _SINK.messages = sink
    try:
        yield
    finally:
        _SINK.messages = None


def take(lf: LoadedFMU):
    """An instance of ``lf`` in the Instantiated state: an idle one reset (a fresh slave
    object), or a new one (debug logging on, to the dispatcher). Raises if a new one cannot
    be instantiated. Call inside :func:`log_to`.

    Instantiation puts the FMU's resources folder first on ``sys.path`` (the slave module,
    planetary_gearbox_fmu.py, for its bundled fmu_gearbox). With fresh instances that folder
    was deleted after each run; this one lives on, and processes started later (Dask's
    LocalCluster workers get the parent's sys.path) would import the bundled fmu_gearbox, which
    has no ``studies``, instead of this one. This process has its fmu_gearbox already and the
    slave module stays imported, so the folder is taken off sys.path again."""
    try:
        return _take(lf)
    finally:
        sys.path[:] = [p for p in sys.path if not str(p).startswith(lf.unzipdir)]


def _take(lf: LoadedFMU):
    from fmpy.fmi2 import FMU2Slave

    while True:
        with _LOCK:
            inst = lf.idle.pop() if lf.idle else None
        if inst is None:
            break
        try:
            inst.reset()
            return inst
        except Exception:  # noqa: BLE001 - e.g. fmi2Fatal: never reuse it
            _free(inst)
    inst = FMU2Slave(guid=lf.md.guid, unzipDirectory=lf.unzipdir, instanceName=None,
                     modelIdentifier=lf.md.coSimulation.modelIdentifier)
    inst.instantiate(visible=False, callbacks=_callbacks(), loggingOn=True)
    return inst


def give_back(lf: LoadedFMU, inst) -> None:
    """Keep ``inst`` for the next run of ``lf`` (reset when taken), or free it if ``lf`` is
    no longer the current load of its file or enough instances are idle."""
    with _LOCK:
        keep = _LOADED.get(str(lf.path)) is lf and len(lf.idle) < IDLE_MAX
        if keep:
            lf.idle.append(inst)
    if not keep:
        _free(inst)


def unload_all() -> None:
    """Free every idle instance and delete the extracted directories (at interpreter exit,
    while Python still runs: fmi2FreeInstance releases the slave object under the GIL)."""
    with _LOCK:
        loaded = list(_LOADED.values())
        _LOADED.clear()
    for lf in loaded:
        with _LOCK:
            idle, lf.idle = lf.idle, []
        for inst in idle:
            _free(inst)
        shutil.rmtree(lf.unzipdir, ignore_errors=True)


atexit.register(unload_all)


def cached_paths() -> list[str]:
    """Resolved paths of the FMUs loaded in this process (for tests and diagnostics)."""
    with _LOCK:
        return sorted(_LOADED)
