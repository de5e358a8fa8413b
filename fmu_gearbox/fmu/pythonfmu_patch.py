"""Fixes of pythonfmu 0.7.0's Linux FMU binary, applied at build time to every pythonfmu FMU
this project builds (:func:`build_fmu`). Each fix replaces known bytes at known offsets of
exported functions; a binary whose bytes differ is left alone with a warning.

**exit** — a use-after-free at process exit. The binary keeps the interpreter holder in a global
``std::shared_ptr<PyState>`` and resets it from ``finalizePythonInterpreter``, an ELF destructor
(``__attribute__((destructor))``). At ``exit()`` glibc runs the C++ static destructors
(``__cxa_atexit``) before the ELF destructors (``_dl_fini``): the shared_ptr is destroyed first
(which already releases the holder, and in a C master finalizes Python), then
``finalizePythonInterpreter`` decrements the use count inside the freed control block.
valgrind: "Invalid read of size 4 at finalizePythonInterpreter ... inside a block of size 128
free'd" by ``__run_exit_handlers``. Whether the write lands on malloc's free-list pointers
depends on the heap layout; seen here: fmpy hosts that had finished their work aborting at exit
("corrupted double-linked list") in 0-100 % of runs, with or without fmi2FreeInstance, and a C
master aborting at every exit ("free(): corrupted unsorted chunks"). The static destructor does
everything the function would (also at dlclose, where ``__cxa_finalize`` runs it), so the
function is made to return at once: after its ``endbr64`` landing pad, one ``ret``.

**discard** — the terminated flag. ``fmi2DoStep`` sets ``wantsToTerminate`` (what
``fmi2GetBooleanStatus(fmi2Terminated)`` returns) on every discard and never clears it, and the
Python slave has no way to say otherwise: ``PySlaveInstance::Step`` reduces ``do_step``'s result
to a bool with ``PyObject_IsTrue`` (pythonfmu-export/src/pythonfmu/PySlaveInstance.cpp and
fmi2.cpp at the 0.7.0 release). Our FMUs keep their last valid state on a discard and accept a
retry, so the flag said the opposite of what they do. The fix reads ``do_step``'s result as an
integer instead (``PyLong_AsLong``; a Python bool is 0 or 1, so slaves returning bools behave as
before, except for the flag): 1 is fmi2OK, any other value fmi2Discard with ``fmi2Terminated =
value >> 1``, so 0 says "retry possible" and 2 "no retry can succeed". Three sites: the call in
Step's lambda, the store of its byte (``setne`` becomes ``mov %al``), and ``fmi2DoStep``'s test
and discard branch (``cmp $1``; ``wantsToTerminate = al >> 1``; ``lastSuccessfulTime`` is still
set to the current communication point). A slave returns 2 as an int subclass that is false in
a boolean context (``planetary_gearbox_fmu.DISCARD_TERMINATED``), so pythonfmu's stock binary
(win64) still reads it as a discard.

The **win64** DLL (pythonfmu's stock binary) needs neither fix for exit: its
``finalizePythonInterpreter`` is never called. pythonfmu's ``DllMain`` is defined inside an
anonymous namespace (internal linkage), so MSVC's CRT links its default ``DllMain`` instead
(disassembly of the DLL: the CRT's ``dllmain_dispatch`` calls a stub that only calls
``DisableThreadLibraryCalls``); no instruction or pointer in the image refers to the exported
function (tests/test_fmu_contract.py checks it with pefile). At unload only the C++ static
destructor of the ``shared_ptr`` runs, once. The discard fix is not applied there (the stock
DLL keeps reporting every discard as terminated). Windows itself cannot be run here.
"""
from __future__ import annotations

import io
import struct
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

from elftools.elf.elffile import ELFFile

SYMBOL = "finalizePythonInterpreter"
# endbr64; push %rbp; pxor %xmm0,%xmm0; push %rbx  (pythonfmu 0.7.0, linux64)
KNOWN_PROLOGUE = bytes.fromhex("f30f1efa55660fefc053")
ENDBR64 = bytes.fromhex("f30f1efa")
RET = b"\xc3"
STEP_LAMBDA = ("_ZNSt17_Function_handlerIFv16PyGILState_STATEEZN15PySlaveInstance4StepEddEUlS0_E_E"
               "9_M_invokeERKSt9_Any_dataOS0_")  # the lambda inside PySlaveInstance::Step


@dataclass(frozen=True)
class Site:
    """Bytes ``old`` at ``offset`` bytes into the code of dynamic symbol ``symbol`` become
    ``new``; ``call`` names the PLT targets (old, new) of a ``call rel32`` at that place."""

    symbol: str
    offset: int
    old: bytes = b""
    new: bytes = b""
    call: tuple[str, str] | None = None


PATCHES = {
    "exit": [Site(SYMBOL, 0, KNOWN_PROLOGUE, ENDBR64 + RET + KNOWN_PROLOGUE[5:])],
    "discard": [
        # call PyObject_IsTrue -> call PyLong_AsLong
        Site(STEP_LAMBDA, 0x5C, call=("PyObject_IsTrue", "PyLong_AsLong")),
        # mov 0x8(%rbx),%rdx; test %eax,%eax; mov 0x0(%rbp),%eax; setne (%rdx)
        #  -> mov 0x8(%rbx),%rdx; mov %al,(%rdx); mov 0x0(%rbp),%eax; nopl (%rax)
        Site(STEP_LAMBDA, 0x61, bytes.fromhex("488b530885c08b45000f9502"),
             bytes.fromhex("488b530888028b45000f1f00")),
        # test %al,%al; jne ok; movsd (%rsp),%xmm2; movb $1,0x8(%rbx); mov $2,%eax;
        # movsd %xmm2,(%rbx)
        #  -> cmp $1,%al; je ok; mov (%rsp),%rdx; mov %rdx,(%rbx); shr %al; mov %al,0x8(%rbx);
        #     mov $2,%eax; nop
        Site("fmi2DoStep", 0x34, bytes.fromhex("84c07530f20f101424c6430801b802000000f20f1113"),
             bytes.fromhex("3c017430488b1424488913d0e8884308b80200000090")),
    ],
}


def symbol_file_offset(so: bytes, name: str = SYMBOL) -> int:
    """File offset [bytes] of a dynamic symbol's code in an ELF shared library."""
    elf = ELFFile(io.BytesIO(so))
    return _symbol_offset(elf, name)


def _symbol_offset(elf: ELFFile, name: str) -> int:
    dynsym = elf.get_section_by_name(".dynsym")
    syms = dynsym.get_symbol_by_name(name) if dynsym is not None else None
    if not syms:
        raise LookupError(f"{name} not in the dynamic symbol table")
    return next(iter(elf.address_offsets(syms[0]["st_value"])))


def plt_stubs(elf: ELFFile) -> dict[str, int]:
    """Imported function name -> virtual address of its ``.plt.sec`` stub (``endbr64; bnd jmp
    *GOT(%rip)``, 16 bytes each), matched through the GOT slots of ``.rela.plt``."""
    rela, sec = elf.get_section_by_name(".rela.plt"), elf.get_section_by_name(".plt.sec")
    if rela is None or sec is None:
        return {}
    symtab = elf.get_section(rela["sh_link"])
    slot = {r["r_offset"]: symtab.get_symbol(r["r_info_sym"]).name for r in rela.iter_relocations()}
    data, base, out = sec.data(), sec["sh_addr"], {}
    for i in range(0, len(data) - 15, 16):
        if data[i:i + 7] == ENDBR64 + b"\xf2\xff\x25":
            got = base + i + 11 + struct.unpack_from("<i", data, i + 7)[0]
            if got in slot:
                out[slot[got]] = base + i
    return out


def _site_bytes(elf: ELFFile, site: Site, stubs: dict) -> tuple[int, bytes, bytes]:
    """(file offset, old bytes, new bytes) of a site in this binary."""
    off = _symbol_offset(elf, site.symbol) + site.offset
    if site.call is None:
        return off, site.old, site.new
    vaddr = next(iter(s["sh_addr"] + off - s["sh_offset"] for s in elf.iter_sections()
                      if s["sh_offset"] <= off < s["sh_offset"] + s["sh_size"]
                      and s["sh_addr"]))
    rel = [b"\xe8" + struct.pack("<i", stubs[name] - (vaddr + 5)) for name in site.call]
    return off, rel[0], rel[1]


def patched(so: bytes, which=("exit", "discard")) -> tuple[bytes, str]:
    """(library, what was done per fix): each fix of ``which`` applied where all its sites
    hold the known bytes, reported "already patched" where they hold the new ones, else left
    alone with the reason."""
    try:
        elf = ELFFile(io.BytesIO(so))
        stubs = plt_stubs(elf)
    except Exception as e:  # noqa: BLE001 - not an ELF we know
        return so, "; ".join(f"{k}: left alone: {e}" for k in which)
    out, notes = bytearray(so), []
    for name in which:
        try:
            sites = [_site_bytes(elf, s, stubs) for s in PATCHES[name]]
        except Exception as e:  # noqa: BLE001 - a symbol or import is missing
            notes.append(f"{name}: left alone: {type(e).__name__}: {e}")
            continue
        now = [bytes(out[o:o + len(a)]) for o, a, _ in sites]
        if all(h == b for h, (_, _, b) in zip(now, sites)):
            notes.append(f"{name}: already patched")
        elif all(h == a for h, (_, a, _) in zip(now, sites)):
            for o, _, b in sites:
                out[o:o + len(b)] = b
            notes.append(f"{name}: patched at file offsets "
                         + ", ".join(f"{o:#x}" for o, _, _ in sites))
        else:
            bad = next(f"{h.hex()} at {o:#x}" for h, (o, a, _) in zip(now, sites) if h != a)
            notes.append(f"{name}: left alone: unknown bytes {bad}")
    return (so if out == so else bytes(out)), "; ".join(notes)


def patch_fmu(fmu: Path) -> str:
    """Rewrite the FMU's linux64 binary in place with :func:`patched`; returns what was done."""
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as z:
        items = [(i, z.read(i.filename)) for i in z.infolist()]
    notes, out = [], []
    for info, data in items:
        if info.filename.startswith("binaries/linux64/") and info.filename.endswith(".so"):
            new, note = patched(data)
            notes.append(f"{info.filename}: {note}")
            if "left alone" in note:
                warnings.warn(f"pythonfmu binary fix not applied to {fmu.name}: {notes[-1]}",
                              stacklevel=2)
            data = new
        out.append((info, data))
    if not notes:
        warnings.warn(f"pythonfmu binary fixes not applied to {fmu.name}: no "
                      f"binaries/linux64/*.so",
                      stacklevel=2)
    if any(new is not old for (_, new), (_, old) in zip(out, items)):
        tmp = fmu.with_suffix(".fmu.tmp")
        with zipfile.ZipFile(tmp, "w") as z:
            for info, data in out:
                z.writestr(info, data)
        tmp.replace(fmu)
    return "; ".join(notes)


def _installed_pythonfmu() -> Path:
    """The installed pythonfmu package folder (the distribution's, whatever ``pythonfmu`` the
    process imported)."""
    from importlib.metadata import distribution
    return Path(distribution("pythonfmu").locate_file("pythonfmu"))


def _has_binaries(pkg: Path) -> bool:
    b = Path(pkg) / "resources" / "binaries"
    return b.is_dir() and any(b.rglob("*.so")) and any(b.rglob("*.dll"))


def build_fmu(script: Path, **kwargs) -> Path:
    """pythonfmu's ``FmuBuilder.build_FMU(script, **kwargs)`` followed by :func:`patch_fmu`:
    every pythonfmu FMU this project builds goes through here.

    The builder copies the FMI binaries from its own package folder. In a process that has
    instantiated one of our FMUs, ``import pythonfmu`` is the copy inside that FMU's
    resources (pythonfmu's loader puts them first on sys.path), which has no binaries: built
    there, an FMU came out without any (and libcosim segfaulted loading it). So the builder
    takes them from the installed distribution, and an FMU without a linux64 and a win64
    binary is an error, never a result."""
    import pythonfmu.builder as pb
    here = Path(pb.HERE)
    if not _has_binaries(here):
        installed = _installed_pythonfmu()
        if not _has_binaries(installed):
            raise RuntimeError(f"pythonfmu at {installed} has no resources/binaries: "
                               f"reinstall pythonfmu")
        pb.HERE = installed
    try:
        fmu = Path(pb.FmuBuilder.build_FMU(script, **kwargs))
    finally:
        pb.HERE = here
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
    for plat, ext in (("linux64", ".so"), ("win64", ".dll")):
        if not any(n.startswith(f"binaries/{plat}/") and n.endswith(ext) for n in names):
            fmu.unlink(missing_ok=True)
            raise RuntimeError(f"built {fmu.name} without a binaries/{plat}/*{ext} "
                               f"(pythonfmu builder at {pb.HERE})")
    patch_fmu(fmu)
    return fmu
