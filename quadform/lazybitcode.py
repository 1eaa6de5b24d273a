"""numba's cached libraries loaded without parsing their bitcode until something links them.

A function numba loads from its cache comes as object code, which MCJIT loads and runs, and as
bitcode: the library's module *for linking* (``CPUCodeLibrary._get_module_for_linking``), which
a later compile of a function that calls this one links in. numba parses that bitcode as it
loads (``CPUCodeLibrary._unserialize``) and records every name the module defines
(``JitEngine._load_defined_symbols``), which ``get_pointer_to_function`` checks before it asks
MCJIT for an address. A warm run links nothing: IV-A's 11 libraries (the loop, 9 trampolines,
numba's runtime) spent ~14-20 ms of a fresh process's ~0.5 s parsing bitcode, and ~6-8 ms
recording names from it.

``deferring()``, around a cache load (``quadform.kernelcache.load_cached``), keeps the bitcode
of a library loaded as object code unparsed. It records instead the names its object code
defines: the global and weak symbols of the ELF object's symbol table (the function, its
wrappers, its environment). They are a subset of numba's names; the rest are private constants
(``.const.*``) that nothing looks up by name. The bitcode is parsed and its names recorded the
first time either is needed:
- the library is linked into a compile (``_shared_module``, read by ``_get_module_for_linking``);
- the engine is asked about a name no object code defined (``is_symbol_defined``, which then
  parses every library still waiting).

Objects other than 64-bit little-endian ELF (macOS, Windows) are loaded by numba as before.
"""
from __future__ import annotations

import contextlib
import threading
import weakref
from typing import Any, Iterator

from .elfsyms import symbols

_lock = threading.RLock()
#: libraries whose bitcode is not parsed yet
_waiting: weakref.WeakSet[Any] = weakref.WeakSet()
_original: list[Any] = []  # JITCPUCodegen.unserialize_library, once deferring() ran
_lazy_class: list[type] = []  # the JITCodeLibrary subclass of a library whose bitcode waits


def defined_symbols(obj: bytes) -> set[str] | None:
    """The names of the defined global and weak symbols of an ELF64 little-endian object file,
    or None if ``obj`` is not one (or is malformed)."""
    try:
        return symbols(obj)[0]
    except ValueError:
        return None


def _parse(lib: Any) -> None:
    """Parse ``lib``'s bitcode and record its names, as numba's load would have."""
    from llvmlite import binding as ll

    with _lock:
        bitcode = lib.__dict__.pop("_qf_bitcode", None)
        if bitcode is None:
            return
        module = ll.parse_bitcode(bitcode)
        lib.__dict__["_qf_shared_module"] = module
        lib._codegen._engine._load_defined_symbols(module)
        _waiting.discard(lib)


def _shared_module_get(lib: Any) -> Any:
    if "_qf_bitcode" in lib.__dict__:
        _parse(lib)
    return lib.__dict__.get("_qf_shared_module")


def _shared_module_set(lib: Any, module: Any) -> None:
    lib.__dict__["_qf_shared_module"] = module


def _lazy(cls: type) -> type:
    if not _lazy_class:
        _lazy_class.append(type("LazyJITCodeLibrary", (cls,), {
            "__module__": __name__,
            "__doc__": "A JITCodeLibrary whose module for linking is parsed on first use (quadform.lazybitcode).",
            "_shared_module": property(_shared_module_get, _shared_module_set),
        }))
    return _lazy_class[0]


def _watch(engine: Any) -> None:
    """``engine.is_symbol_defined``: a name not found parses the waiting libraries, then looks again."""
    if engine.__dict__.get("_qf_watched"):
        return
    found = engine.is_symbol_defined

    def is_symbol_defined(name: str) -> bool:
        if found(name):
            return True
        return complete() > 0 and found(name)

    engine.is_symbol_defined = is_symbol_defined
    engine._qf_watched = True


def _unserialize_library(codegen: Any, serialized: Any) -> Any:
    """``Codegen.unserialize_library``, with an object-code library's bitcode left to wait."""
    from numba.core.codegen import JITCodeLibrary

    try:
        name, kind, data = serialized
        object_code, bitcode = data
    except (TypeError, ValueError):
        return _original[0](codegen, serialized)
    names = defined_symbols(object_code) if kind == "object" else None
    if names is None or codegen._library_class is not JITCodeLibrary:
        return _original[0](codegen, serialized)
    lib = codegen.create_library(name)
    lib.__class__ = _lazy(JITCodeLibrary)
    lib.__dict__.pop("_shared_module", None)  # the property's from now on
    # as CPUCodeLibrary._unserialize, but the bitcode kept and the object's names recorded
    lib.enable_object_caching()
    lib._set_compiled_object(object_code)
    lib.__dict__["_qf_bitcode"] = bitcode
    lib.__dict__["_qf_object"] = object_code  # numba drops its copy once MCJIT has it (quadform.runimage)
    lib._finalize_final_module()
    engine = codegen._engine
    _watch(engine)
    engine._defined_symbols |= names
    with _lock:
        _waiting.add(lib)
    return lib


@contextlib.contextmanager
def deferring() -> Iterator[None]:
    """Load numba's cache with the bitcode of object-code libraries left to wait (see above).

    The caller holds numba's compiler lock (no compile, no other load meanwhile)."""
    from numba.core.codegen import JITCPUCodegen

    if not _original:
        _original.append(JITCPUCodegen.unserialize_library)
    own = "unserialize_library" in JITCPUCodegen.__dict__  # else inherited from Codegen
    JITCPUCodegen.unserialize_library = _unserialize_library
    try:
        yield
    finally:
        if own:
            JITCPUCodegen.unserialize_library = _original[0]
        else:
            del JITCPUCodegen.unserialize_library


def complete() -> int:
    """Parse the bitcode of every library still waiting; returns how many there were."""
    with _lock:
        libs = list(_waiting)
        for lib in libs:
            _parse(lib)
    return len(libs)


def waiting() -> int:
    """How many libraries alive have their bitcode unparsed (tests, diagnostics)."""
    with _lock:
        return len(_waiting)
