"""Work around a use-after-free at process exit in pythonfmu 0.7.0's FMU binary (Linux).

The binary keeps the interpreter holder in a global ``std::shared_ptr<PyState>`` and resets it
from ``finalizePythonInterpreter``, a ``__attribute__((destructor))`` function. At ``exit()``
glibc runs the C++ static destructors (``__cxa_atexit``) before the ELF destructors
(``_dl_fini``), so the shared_ptr is destroyed first and ``finalizePythonInterpreter`` then
decrements the use count inside the freed control block. Whether that write lands on malloc's
free-list pointers depends on the heap layout: seen here as a host that had finished its work
aborting at exit with glibc's "corrupted double-linked list" in 0 to 100 % of runs, with or
without fmi2FreeInstance (valgrind: "Invalid read of size 4 at finalizePythonInterpreter ...
inside a block of size 128 free'd" by ``__run_exit_handlers``).

The fix from our side: when the interpreter belongs to the host (a Python master such as fmpy),
call ``finalizePythonInterpreter`` from a Python ``atexit`` hook, i.e. while the shared_ptr is
still alive. It then releases the holder normally (its worker thread has already returned,
because the interpreter was running when the FMU was loaded), and the later calls at exit find
an empty pointer. When pythonfmu started the interpreter itself (a C master), the interpreter's
main thread is pythonfmu's worker and Py_Finalize runs from inside that holder's destructor, so
the hook must not touch it there; it is not registered.
"""
from __future__ import annotations

import atexit
import ctypes
import os
import sys
import threading
from pathlib import Path

_guarded: set[str] = set()


def fmu_binary(resources: str | os.PathLike | None, model_identifier: str) -> Path | None:
    """The FMU's own shared library next to its resources directory (None if absent)."""
    if resources is None:
        return None
    so = Path(resources).parent / "binaries" / "linux64" / f"{model_identifier}.so"
    return so if so.is_file() else None


def host_owns_interpreter() -> bool:
    """True when the interpreter's main thread is the process's main thread (Linux: tid ==
    pid), i.e. a Python process loaded the FMU rather than pythonfmu starting Python."""
    return threading.main_thread().native_id == os.getpid()


def _loaded(so: Path):
    """Handle of an already loaded library, or None (never loads it)."""
    try:
        return ctypes.CDLL(str(so), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    except OSError:
        return None


def _release(so: Path) -> None:
    lib = _loaded(so)
    fn = getattr(lib, "finalizePythonInterpreter", None) if lib is not None else None
    if fn is not None:
        fn.restype = None
        fn()


def guard_exit(resources: str | os.PathLike | None, model_identifier: str) -> bool:
    """Register the exit hook for this FMU's binary once per process; True if registered
    (Linux, Python host, binary present and loaded in this process)."""
    if not sys.platform.startswith("linux") or not host_owns_interpreter():
        return False
    so = fmu_binary(resources, model_identifier)
    if so is None:
        return False
    key = str(so.resolve())
    if key in _guarded:
        return True
    if _loaded(so) is None:  # e.g. the builder instantiating the class to write the XML
        return False
    _guarded.add(key)
    atexit.register(_release, Path(key))
    return True
