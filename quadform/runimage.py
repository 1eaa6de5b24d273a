"""A run's machine code loaded with llvmlite alone: a warm run that does not import numba.

A warm fresh process spent ~0.1-0.25 s importing numba (and ~30 ms more in numba's cache load)
only to hand the cached machine code of the loop and its trampolines to LLVM. After a run that
had numba, ``save`` writes a *run image* (``$QUADFORM_CACHE/images/run_<key>.pkl``): the object
code of the loop (the ELF object numba cached: the loop and its CPython wrapper), of each
trampoline the loop calls by address, and of numba's runtime library (NRT); the symbol names of
the wrapper and the trampolines; the environments their code refers to (module name and
constants). ``load`` puts those objects into an MCJIT engine of its own (``llvmlite.binding``),
with the symbols numba's target context registers (``numba.core.base._load_global_helpers``,
``numba.core.runtime.nrt._Runtime.initialize``) from numba's C extension modules, loaded as
files without importing the ``numba`` package; sets each environment's global as
``CPUCodegen.set_env`` does, and makes the callable as ``CPUContext.get_executable`` does
(``_dynfunc.make_function``). The loop is then called with the same arguments as numba's
overload, with the same bits (tests/engine/test_runimage.py).

The key (``key``) is what the machine code was compiled from: the loop's cache key (its
generated source, the kernels compiled into it, their modules' contents, the numba / numpy /
Python versions), the structure of the loop's arguments (their numba types, by
``quadform.argtypes``' key), and for each trampoline its kernel, layout, type tag and the
contents of every file it may use (``quadform.kernelcache.dependencies``). The image holds the
host's target triple, CPU name and features, and is used only on that host (numba's cache keys
its code the same way), and only when no ``NUMBA_*`` variable but ``NUMBA_CACHE_DIR`` is set
(they can change what numba compiles). Before the objects are finalised every symbol they leave
undefined is looked up (in each other, or in the process: ``llvmlite.binding.address_of_symbol``);
one missing (MCJIT would abort the process) or any other surprise leaves the run to numba.
``QUADFORM_RUN_IMAGE=0`` turns images off.

Shipped images: ``quadform.precompile`` runs its child with ``QUADFORM_RUN_IMAGE=generic`` beside
``NUMBA_CPU_NAME=generic``, so that the images of the code it compiles for a generic CPU are
written (their host: the target triple and ``generic``) and shipped with numba's cache files; a
miss in ``$QUADFORM_CACHE`` is looked up in the shipped folders of this numba version
(``quadform.kernelcache.shipped_roots``), and a generic image is used on any CPU of its triple.
A wheel's first run of a shipped scenario then imports no numba either.
"""
from __future__ import annotations

import ctypes
import glob
import hashlib
import importlib.util
import os
import pickle
import sys
import threading
import types as pytypes
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from . import versions
from .elfsyms import symbols
from .kernelcache import shipped_roots, write_atomic

#: bump when what an image holds changes meaning
IMAGE_VERSION = 1
ENV = "QUADFORM_RUN_IMAGE"
_ENV_PREFIX = "_ZN08NumbaEnv"

_lock = threading.Lock()
_loaded: dict[str, Image] = {}
_runtime: dict[str, Any] = {}  # numba's C modules and the symbols, once per process
#: what this process did (for tests and benchmarks): images loaded / written / refused (why)
stats: dict[str, Any] = {"loaded": 0, "saved": 0, "refused": []}


@dataclass
class Image:
    """A loaded run image: the loop's callable and the trampolines' addresses (in ``addr_calls`` order)."""

    loop: Callable
    addresses: list[int]
    keep: tuple  # the engine and the environments the code points to


def _mode() -> str | None:
    """"host" (images of this host's code), "generic" (``quadform.precompile``'s child, with
    ``QUADFORM_RUN_IMAGE=generic`` and ``NUMBA_CPU_NAME=generic``: images to ship), or None (off)."""
    value = os.environ.get(ENV, "1")
    settings = {k: v for k, v in os.environ.items() if k.startswith("NUMBA_") and k != "NUMBA_CACHE_DIR"}
    if value == "0":
        return None
    if value == "generic":
        return "generic" if settings == {"NUMBA_CPU_NAME": "generic"} else None
    return None if settings else "host"


def enabled() -> bool:
    """Whether images are used (module docstring)."""
    return _mode() is not None


def key(loop_key: str, args: Sequence[Any], calls: Sequence[tuple[Callable, str, tuple, Any]]) -> str | None:
    """The image's key (module docstring), or None if an argument's type is not known without numba."""
    from . import argtypes, kernelcache, paramtypes

    h = hashlib.sha256(f"{IMAGE_VERSION}|{loop_key}|{versions.numba()}|{versions.llvmlite()}".encode())
    for a in args:
        k = argtypes._key(a)
        if k is None:
            return None
        h.update(paramtypes._spell(k).encode())
    for fn, layout, tys, ptype in calls:
        ptag = "" if ptype is None else kernelcache.type_tag((ptype,))
        h.update(f"|{fn.__module__}.{fn.__qualname__}|{layout}|{kernelcache.type_tag(tys)}|{ptag}|"
                 f"{kernelcache.TRAMPOLINE_VERSION}".encode())
        h.update(_sources_digest(fn))
    return h.hexdigest()[:32]


_digests: dict[Callable, bytes] = {}


def _sources_digest(fn: Callable) -> bytes:
    """A digest of the contents of every file kernel ``fn``'s trampoline may use (once per process,
    as numba compiles or loads a function once per process)."""
    got = _digests.get(fn)
    if got is None:
        from . import kernelcache

        here = Path(__file__).parent
        files = {*kernelcache.dependencies(fn), *(str(here / f) for f in ("ccall.py", "kcall.py", "pinned.py", "paramtypes.py"))}
        h = hashlib.sha256()
        for digest in sorted(hashlib.sha256(Path(f).read_bytes()).digest() for f in files):
            h.update(digest)
        got = _digests[fn] = h.digest()
    return got


def _path(k: str) -> Path:
    from .compiled import cache_dir

    return cache_dir() / "images" / f"run_{k}.pkl"


# -- writing --------------------------------------------------------------------------------------
def object_code(library: Any) -> bytes | None:
    """The ELF object of a numba code library: kept by ``quadform.lazybitcode`` at a cache load,
    or numba's own right after a compile; None if neither is there."""
    obj = library.__dict__.get("_qf_object") or getattr(library, "_compiled_object", None)
    return obj if isinstance(obj, bytes) else None


def _environments(objs: Sequence[bytes]) -> list[tuple[str, str, bytes]]:
    """The environments the objects' code refers to, as numba's cache keeps them."""
    from numba.core.environment import lookup_environment

    out: dict[str, tuple[str, str, bytes]] = {}
    for obj in objs:
        for name in sorted(symbols(obj)[0]):
            if name.startswith(_ENV_PREFIX) and name not in out:
                env = lookup_environment(name)
                # as numba's CompileResult._find_referenced_environments: an environment no longer
                # alive, or of dynamic code, is not restored by numba's cache load either
                if env is not None and env.can_cache():
                    out[name] = (name, str(env.globals.get("__name__")), pickle.dumps(list(env.consts)))
    return list(out.values())


def save(k: str, loop_cres: Any, tramp_cres: Sequence[Any], nrt_object: bytes | None) -> bool:
    """Write the image ``k`` of a loop's and its trampolines' compile results (numba's
    ``CompileResult``); False (nothing written) if something it needs is not there."""
    path = _path(k)
    if path.is_file():
        return False
    try:
        from llvmlite import binding as ll

        loop = object_code(loop_cres.library)
        tramps = [object_code(c.library) for c in tramp_cres]
        if nrt_object is None or loop is None or any(t is None for t in tramps):
            stats["refused"].append("object code not kept")
            return False
        fd = loop_cres.fndesc
        data = {
            "version": IMAGE_VERSION,
            "host": _host(ll) if _mode() != "generic" else (ll.get_process_triple(), "generic", ""),
            "nrt": nrt_object,
            "loop": (loop, fd.llvm_cpython_wrapper_name, fd.env_name, fd.modname, fd.qualname,
                     pickle.dumps(list(loop_cres.environment.consts))),
            "tramps": [(obj, c.fndesc.llvm_func_name) for obj, c in zip(tramps, tramp_cres)],
            "envs": _environments([loop, *tramps]),  # type: ignore[list-item]
        }
        blob = pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as e:  # noqa: BLE001 - an optimisation only
        stats["refused"].append(f"not written: {type(e).__name__}: {e}")
        return False
    try:
        write_atomic(path, blob)
    except OSError:
        return False
    stats["saved"] += 1
    return True


def _host(ll: Any) -> tuple[str, str, str]:
    return (ll.get_process_triple(), ll.get_host_cpu_name(), ll.get_host_cpu_features().flatten())


# -- loading --------------------------------------------------------------------------------------
def _extension(name: str) -> Any:
    """numba's C extension module ``name`` (e.g. ``numba._helperlib``), imported as a file where
    numba is not imported (its ``__init__`` is what a warm run avoids)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec("numba")
    assert spec is not None and spec.submodule_search_locations
    root = list(spec.submodule_search_locations)[0]
    rel = name.split(".", 1)[1].replace(".", "/")
    files = glob.glob(f"{glob.escape(root)}/{rel}.*.so") + glob.glob(f"{glob.escape(root)}/{rel}.*.pyd")
    if len(files) != 1:
        raise ImportError(f"{name}: {len(files)} extension files in {root}")
    espec = importlib.util.spec_from_file_location(name, files[0])
    assert espec is not None and espec.loader is not None
    module = importlib.util.module_from_spec(espec)
    espec.loader.exec_module(module)
    sys.modules[name] = module  # numba, imported later, takes this one
    return module


def _install_runtime() -> dict[str, Any]:
    """numba's C helpers as LLVM symbols, as numba's target context registers them (once)."""
    with _lock:
        if _runtime:
            return _runtime
        import builtins

        from llvmlite import binding as ll

        helperlib, dynfunc = _extension("numba._helperlib"), _extension("numba._dynfunc")
        nrt = _extension("numba.core.runtime._nrt_python")
        if "numba.core.runtime.nrt" not in sys.modules:
            nrt.memsys_use_cpython_allocator()  # what importing numba.core.runtime.nrt does
        ll.add_symbol("_Py_NoneStruct", id(None))  # numba.core.base._load_global_helpers
        for helpers in (helperlib.c_helpers, dynfunc.c_helpers):
            for name, addr in helpers.items():
                ll.add_symbol("numba_" + name, addr)
        for obj in builtins.__dict__.values():
            if isinstance(obj, type) and issubclass(obj, BaseException):
                ll.add_symbol(f"PyExc_{obj.__name__}", id(obj))
        for name, addr in nrt.c_helpers.items():  # numba.core.runtime.nrt._Runtime.initialize
            ll.add_symbol(name if name.startswith("_") else f"NRT_{name}", addr)
        ll.initialize_native_target()
        ll.initialize_native_asmprinter()
        _runtime.update(ll=ll, dynfunc=dynfunc)
        return _runtime


def load(k: str) -> Image | None:
    """The image ``k`` loaded (once per process), or None if there is none or it cannot be used."""
    with _lock:
        got = _loaded.get(k)
    if got is not None:
        return got
    blob = None
    for path in [_path(k), *(root / "images" / _path(k).name for root, _ in shipped_roots())]:
        try:
            blob = path.read_bytes()
            break
        except OSError:
            continue
    if blob is None:
        return None
    try:
        got = _load(pickle.loads(blob))
    except Exception as e:  # noqa: BLE001 - an optimisation only: numba loads the run instead
        stats["refused"].append(f"{type(e).__name__}: {e}")
        return None
    if got is None:
        return None
    with _lock:
        _loaded[k] = got
    stats["loaded"] += 1
    return got


def _load(data: dict) -> Image | None:
    if data.get("version") != IMAGE_VERSION:
        stats["refused"].append("another image version")
        return None
    rt = _install_runtime()
    ll, dynfunc = rt["ll"], rt["dynfunc"]
    host = _host(ll)
    if tuple(data["host"]) not in (host, (host[0], "generic", "")):  # generic: any CPU of the triple runs it
        stats["refused"].append("compiled for another host")
        return None
    loop_obj, wrapper, env_name, modname, qualname, consts = data["loop"]
    objects = [data["nrt"], loop_obj, *[obj for obj, _ in data["tramps"]]]
    target = ll.Target.from_triple(ll.get_process_triple())
    tm = target.create_target_machine(cpu=ll.get_host_cpu_name(), reloc="static", codemodel="jitdefault", jit=True)
    # (an engine makes LLVM search the process's own symbols too: the C API of Python, libm)
    engine = ll.create_mcjit_compiler(ll.parse_assembly(""), tm)
    defined: set[str] = set()
    undefined: set[str] = set()
    for obj in objects:
        d, u = symbols(obj)
        defined |= d
        undefined |= u
    missing = sorted(s for s in undefined - defined if not ll.address_of_symbol(s))
    if missing:  # MCJIT would abort the process on the first of them
        stats["refused"].append(f"unresolved symbols: {', '.join(missing[:5])}")
        return None
    for obj in objects:
        engine.add_object_file(ll.ObjectFileRef.from_data(obj))
    engine.finalize_object()
    envs = []

    def set_env(name: str, env: Any) -> None:  # as CPUCodegen.set_env
        addr = engine.get_global_value_address(name)
        if not addr:
            raise ValueError(f"no environment global {name}")
        ctypes.c_void_p.from_address(addr).value = id(env)
        envs.append(env)

    main = dynfunc.Environment({"__name__": modname})
    main.consts[:] = pickle.loads(consts)
    for name, mod, cs in data["envs"]:
        if name == env_name:
            continue
        env = dynfunc.Environment({"__name__": mod})
        env.consts[:] = pickle.loads(cs)
        set_env(name, env)
    set_env(env_name, main)
    addresses = [engine.get_function_address(sym) for _, sym in data["tramps"]]
    entry = engine.get_function_address(wrapper)
    if not entry or not all(addresses):
        raise ValueError("a function of the image has no address")
    keep = (engine, tm, envs)
    loop = dynfunc.make_function(pytypes.ModuleType(modname), qualname.split(".")[-1],
                                 f"compiled wrapper for {qualname!r} (quadform.runimage)", entry, main, keep)
    return Image(loop, addresses, keep)
