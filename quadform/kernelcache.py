"""Kernels compiled once per (function, argument types), cached on disk, called by address.

The compiled path (``quadform.compiled``) generates one loop per diagram. With the kernels
compiled *into* that loop every new diagram structure pays for typing, lowering and LLVM-
optimising every kernel again, inside one large function. Here each kernel function a block gives
is compiled on its own by numba, for the argument types the loop passes, and its machine code
kept in ``$QUADFORM_CACHE/kernels`` (numba's own cache format, one index per function); the
loop calls it through ``quadform.kcall`` at an address it receives at run time, so the loop's
source -- and numba's cache of it -- does not depend on the kernels' code, and its compile does
not include them.

Invalidation: numba's cache checks only the function's own source file. The index here is
stamped with a hash of every source file the kernel may use (``dependencies``: the files of
the functions it calls, transitively) and of the numba / numpy / Python versions, so that an
edit of a helper in another file recompiles the kernels that call it. The stamp hashes the
files' contents, not their paths (a moved checkout or another venv with the same sources hits
the cache), and it names the index file: two versions of the sources (two installs sharing
one cache, or before and after an edit) keep an index each instead of rewriting one in turn.

The loop does not call a kernel itself but its *trampoline* (``trampoline``): a generated
function, one per (kernel, argument layout), with the kernel's body as its own, that takes the
stage's time, the address of the call's entries in a table of (address, length) of every array
argument (views of the run's buffers) and of every scalar input (its place in the signal
buffer), and the block's parameters (their address where pinned): every such call has the same
argument types, so the loop makes them all from one line over a schedule (``quadform.schedule``).
Calling the kernel itself by address passes every view's seven fields: IV-A ran 11-13 % slower
than with the kernels compiled into the loop (where LLVM strips the unused fields); through the
trampolines it runs as fast or faster (0.90-0.92x in interleaved runs), with the same bits.

Shipped code: a cache miss is looked up in the folders ``shipped`` names (the package's
``quadform/precompiled``, which a wheel built by ``setup.py`` holds, or ``$QUADFORM_PRECOMPILED``)
before numba compiles: numba's cache files written by ``quadform.precompile`` for a generic CPU,
under the same index names, stamps and keys (but the codegen tuple), so only the very code they
were compiled from finds them. The generated loops use the same cache (``cache_for``).

A cold run's trampolines are compiled by this process and a helper process side by side
(``quadform.compilejobs``), each into this cache; the helper's are then loaded from it.

``solver.kernels: by_address`` (the default); ``inline`` compiles the kernels into the loop as
before. What cannot be cached here (a function without a source file, e.g. the generated FMU
kernels of ``quadform.fmu.kernel``) is compiled into the loop either way:
``can_call_by_address`` says which.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.util
import inspect
import os
import sys
import threading
from pathlib import Path
from typing import Any, Callable, Sequence

from . import lazybitcode, lazyenv

_lock = threading.RLock()
_dispatchers: dict[Callable, Any] = {}
#: the object code of numba's runtime library (NRT) as ``initialize_runtime`` loaded or compiled it
nrt_object: list[bytes] = []
_addresses: dict[tuple[Callable, tuple], int] = {}
#: kernels of this process: loaded from the disk cache / compiled (for tests and benchmarks)
#: ("helper": compiled by ``quadform.compilejobs``'s helper process, counted in "compiled" too)
stats: dict[str, Any] = {"loaded": 0, "compiled": 0, "compiled_names": [], "shipped": 0, "helper": 0}


def type_tag(argtys: Sequence[Any]) -> str:
    """A short fingerprint of a tuple of numba types (what ``quadform.kcall.kcall``'s ``tag`` holds)."""
    return hashlib.sha256(repr(tuple(str(t) for t in argtys)).encode()).hexdigest()[:16]


def source_file(fn: Callable) -> str | None:
    """The kernel function's source file, or None if it has none (generated code)."""
    if getattr(fn, "__quadform_source__", None) is not None:
        return None
    try:
        f = inspect.getsourcefile(fn)
    except TypeError:
        return None
    return f if f and os.path.isfile(f) else None


def can_call_by_address(fn: Callable) -> bool:
    """Whether ``fn`` can be compiled and cached on its own: a module-level function with a
    source file (a closure's captured values are not in its source: two closures of one
    ``def`` would share a cache entry)."""
    return (source_file(fn) is not None and getattr(fn, "__closure__", None) is None
            and "<locals>" not in getattr(fn, "__qualname__", "<locals>"))


def reachable(fn: Callable) -> list[Any]:
    """``fn`` and every Python function it may call, transitively (the names its code reads from
    its globals, attributes of modules it reads, its closure)."""
    import types as pytypes

    found: dict[int, Any] = {}

    def codes(code: Any) -> Any:
        yield code
        for c in code.co_consts:
            if isinstance(c, pytypes.CodeType):
                yield from codes(c)

    def visit(f: Any) -> None:
        f = getattr(f, "py_func", f)  # a numba dispatcher: its Python function
        if not isinstance(f, pytypes.FunctionType) or id(f) in found:
            return
        found[id(f)] = f
        g = f.__globals__
        names = [n for c in codes(f.__code__) for n in c.co_names]
        for n in names:
            obj = g.get(n)
            if isinstance(obj, pytypes.ModuleType):
                for a in names:
                    visit(getattr(obj, a, None))
            else:
                visit(obj)
        for cell in f.__closure__ or ():
            try:
                visit(cell.cell_contents)
            except ValueError:  # an empty cell
                pass

    visit(fn)
    return list(found.values())


def dependencies(fn: Callable) -> list[str]:
    """The source files of ``fn`` and of every Python function it may call (``reachable``)."""
    return sorted({src for f in reachable(fn) if (src := source_file(f))})


def weight(fn: Callable) -> int:
    """How much numba compiles for kernel ``fn``, roughly: the characters of the source of ``fn``
    and of every function it may call (``quadform.compilejobs`` orders its jobs by it)."""
    total = 0
    for f in reachable(fn):
        try:
            total += len(inspect.getsource(f))
        except (OSError, TypeError):
            pass
    return total


def label(fn: Callable, layout: str) -> str:
    """How ``stats["compiled_names"]`` names kernel ``fn``'s trampoline for ``layout``."""
    return f"{fn.__qualname__}[{layout}]"


def _stamp_of(fn: Callable) -> str:
    """What the cache index of ``fn`` is stamped with (see the module docstring)."""
    import numba
    import numpy as np

    from . import ccall, kcall, pinned

    h = hashlib.sha256(f"{numba.__version__}|{np.__version__}|{sys.version}".encode())
    # the files' contents, not their paths: a moved checkout, a venv elsewhere or a cache
    # shared by two installs of the same sources hit the same entries
    for digest in sorted(hashlib.sha256(Path(f).read_bytes()).digest()
                         for f in {*dependencies(fn), ccall.__file__, kcall.__file__, pinned.__file__}):
        h.update(digest)
    return h.hexdigest()


def cache_for(fn: Callable, where: str = "kernels", stamp: str | None = None) -> Any:
    """numba's FunctionCache for ``fn`` in ``cache_dir()/where``, its index stamped with ``stamp``
    (default ``_stamp_of(fn)``, see the module docstring) and named by it; a miss there is looked
    up in the shipped caches (``shipped``) before numba compiles."""
    fn.__quadform_cache__ = (where, stamp if stamp is not None else _stamp_of(fn))
    return _cache_class()(fn)


@functools.cache
def _cache_class() -> type:
    from numba.core import caching

    from .compiled import cache_dir

    class Locator(caching._CacheLocator):
        def __init__(self, py_func: Callable, py_file: str) -> None:
            self._py_file = py_file
            self.where, self._stamp = py_func.__quadform_cache__
            self._path = str(cache_dir() / self.where)

        def ensure_cache_path(self) -> None:
            os.makedirs(self._path, exist_ok=True)

        def get_cache_path(self) -> str:
            return self._path

        def get_source_stamp(self) -> Any:
            return self._stamp

        def get_disambiguator(self) -> str:
            # one index per function and stamp: the sources of two installs (or before and after
            # an edit) each keep their own index, where one index would be rewritten by each
            # in turn, and every run of either would compile again
            return hashlib.sha256(f"{Path(self._py_file).name}|{self._stamp}".encode()).hexdigest()[:10]

        @classmethod
        def from_function(cls, py_func: Callable, py_file: str) -> Any:
            return cls(py_func, py_file) if os.path.isfile(py_file) else None

    class Impl(caching.CompileResultCacheImpl):
        _locator_classes = [Locator]

    class KernelCache(caching.FunctionCache):
        _impl_class = Impl

        def _load_overload(self, sig: Any, target_context: Any) -> Any:
            data = super()._load_overload(sig, target_context)
            if data is None and self._enabled:
                data = _load_shipped(self, sig, target_context)
            return data

    return KernelCache


# -- shipped machine code -----------------------------------------------------------------------
#: the environment variable naming the shipped caches (``os.pathsep``-separated folders); set,
#: even empty, it replaces the package's own ``quadform/precompiled``
SHIPPED_ENV = "QUADFORM_PRECOMPILED"
MANIFEST = "manifest.json"
_shipped: list[tuple[Path, tuple]] | None = None  # (folder, codegen tuple), read once per process


def shipped() -> list[tuple[Path, tuple]]:
    """The shipped caches this process can use: (folder, the codegen tuple their code was
    compiled for), from each folder's ``manifest.json`` (``quadform.precompile`` writes them).
    A folder is used when its numba version is this one's and its code was compiled for a
    generic CPU of this process's target triple (or for exactly this process's CPU)."""
    global _shipped
    if _shipped is None:
        from numba.core.registry import cpu_target

        host = cpu_target.target_context.codegen().magic_tuple()
        _shipped = [(root, magic) for root, magic in shipped_roots()
                    if magic == host or magic == (host[0], "generic", "")]
    return _shipped


def shipped_roots() -> list[tuple[Path, tuple]]:
    """The shipped folders (the package's ``quadform/precompiled``, or ``$QUADFORM_PRECOMPILED``)
    whose manifest names this numba version: (folder, the codegen tuple of their code). Read
    without importing numba (``quadform.runimage`` and ``quadform.paramtypes`` look there too)."""
    import json

    from . import versions

    env = os.environ.get(SHIPPED_ENV)
    roots = [Path(r) for r in env.split(os.pathsep) if r] if env is not None else [Path(__file__).parent / "precompiled"]
    out = []
    for root in roots:
        try:
            m = json.loads((root / MANIFEST).read_text())
            magic = tuple(m["magic"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if m.get("numba") == versions.numba():
            out.append((root, magic))
    return out


def _load_shipped(cache: Any, sig: Any, ctx: Any) -> Any:
    """The compile result for ``sig`` from a shipped cache (the same index name and stamp as in
    ``cache``'s own folder, the shipped codegen tuple in the key), or None."""
    from numba.core import caching

    where = cache._impl.locator.where
    sig_key, _, code_key = cache._index_key(sig, ctx.codegen())
    for root, magic in shipped():
        index = caching.IndexDataCacheFile(str(root / where), cache._impl.filename_base,
                                           cache._impl.locator.get_source_stamp())
        try:
            data = index.load((sig_key, magic, code_key))
            if data is not None:
                data = cache._impl.rebuild(ctx, data)
        except Exception:  # noqa: BLE001 - a damaged shipped file: numba compiles as without it
            data = None
        if data is not None:
            stats["shipped"] += 1
            return data
    return None


def _dispatcher(fn: Callable) -> Any:
    d = _dispatchers.get(fn)
    if d is None:
        import numba

        d = numba.njit(nogil=True)(fn)  # the options register_jitable gives a helper
        d._cache = cache_for(fn)
        _dispatchers[fn] = d
    return d


def cached_address(fn: Callable, argtys: Sequence[Any], compiled_elsewhere: bool = False) -> int | None:
    """The address of ``fn`` compiled for ``argtys`` (returning int64) if this process or the disk
    cache has it (nothing is compiled), else None. ``compiled_elsewhere``: it was compiled for this
    run by ``quadform.compilejobs``'s helper process, so loading it counts in ``stats`` as compiled
    (and under ``"helper"``)."""
    from numba import types

    key = (fn, tuple(argtys))
    with _lock:
        if key not in _addresses:
            cres = load_cached(_dispatcher(fn), types.int64(*argtys))
            if cres is None:
                return None
            if compiled_elsewhere:
                _counted_compiled(fn)
                stats["helper"] += 1
            else:
                stats["loaded"] += 1
            _addresses[key] = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
        return _addresses[key]


def address(fn: Callable, argtys: Sequence[Any], prepare: Callable[[], None], compiled_elsewhere: bool = False) -> int:
    """The address of ``fn`` compiled for ``argtys`` (returning int64): loaded (``cached_address``),
    else compiled (``prepare`` first: what numba needs to compile, e.g. registering helpers)."""
    from numba import types

    with _lock:
        addr = cached_address(fn, argtys, compiled_elsewhere)
        if addr is not None:
            return addr
        prepare()
        d = _dispatcher(fn)
        d.compile(types.int64(*argtys))
        cres = d.overloads[tuple(argtys)]
        _counted_compiled(fn)
        addr = _addresses[(fn, tuple(argtys))] = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
        return addr


def compile_result(fn: Callable, argtys: Sequence[Any]) -> Any:
    """numba's compile result of ``fn`` for ``argtys`` in this process (loaded or compiled), or None."""
    d = _dispatchers.get(fn)
    return None if d is None else d.overloads.get(tuple(argtys))


def _counted_compiled(fn: Callable) -> None:
    stats["compiled"] += 1
    stats["compiled_names"].append(getattr(fn, "__quadform_kernel__", fn.__qualname__))


def load_cached(d: Any, sig: Any, before: Callable[[], None] = lambda: None) -> Any:
    """The compile result of dispatcher ``d`` for ``sig`` from its disk cache, added to ``d``,
    without numba's full initialisation; None on a miss or any surprise (the ordinary call then
    compiles or loads as usual).

    A numba dispatcher loading from its disk cache first refreshes its target context
    (``BaseContext.refresh``: imports and installs every typing and lowering registry of numba,
    about 0.3 s of a fresh process, needed to *compile*, not to run cached code). This looks up
    the cached overload itself (``FunctionCache._load_overload``, what ``Dispatcher.compile``
    calls after the refresh) with only the runtime the code needs (NRT: ``initialize_runtime``). ``before`` runs after
    the load, before the code is installed (``quadform.compiled``: BLAS for np.dot)."""
    try:
        from numba.core.compiler_lock import global_compiler_lock

        with global_compiler_lock:  # sig: a Signature, or the argument types (what a call compiles for)
            got = d.overloads.get(tuple(sig.args) if hasattr(sig, "args") else tuple(sig))
            if got is not None:
                return got
            cache, ctx = d._cache, d.targetctx
            if not getattr(cache, "_enabled", False):
                return None
            initialize_runtime(ctx)
            # numba's own modules not imported for their environments, no bitcode parsed until linked
            with lazyenv.deferring(), lazybitcode.deferring():
                cres = cache._load_overload(sig, ctx)
            before()
            if cres is None or cres.objectmode:
                return None
            ctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
            d.add_overload(cres)
            return cres
    except Exception:  # noqa: BLE001 - an optimisation only
        return None


def initialize_runtime(ctx: Any) -> None:
    """numba's runtime (NRT) initialised as ``rtsys.initialize(ctx)`` does, with its library of
    helper functions loaded from ``$QUADFORM_CACHE`` instead of compiled: numba compiles that
    library from LLVM IR in every process (~45 ms of a fresh process's ~0.5 s). Cached as numba
    caches a function (object code and bitcode), keyed by the numba version and the codegen
    tuple (and LLVM's version); any surprise leaves it to numba."""
    import pickle

    import numba
    from numba.core import config
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.runtime import rtsys

    if rtsys._init or config.NRT_STATS:
        rtsys.initialize(ctx)
        return
    from .compiled import cache_dir

    try:
        from llvmlite import binding as ll
        from numba.core.runtime import _nrt_python, nrtdynmod

        codegen = ctx.codegen()
        tag = hashlib.sha256(repr((numba.__version__, ll.llvm_version_info, codegen.magic_tuple())).encode()).hexdigest()[:16]
        path = cache_dir() / f"nrt_{tag}.pkl"
        with global_compiler_lock:
            if rtsys._init:
                return
            for name, addr in _nrt_python.c_helpers.items():  # as _Runtime.initialize
                ll.add_symbol(name if name.startswith("_") else f"NRT_{name}", addr)
            try:
                serialized = pickle.loads(path.read_bytes())
                library = codegen.unserialize_library(serialized)
            except (OSError, pickle.UnpicklingError, EOFError, ValueError, TypeError):
                ir_mod, library = nrtdynmod.create_nrt_module(ctx)  # as compile_nrt_functions
                library.enable_object_caching()
                library.add_ir_module(ir_mod)
                library.finalize()
                serialized = library.serialize_using_object_code()
                try:
                    write_atomic(path, pickle.dumps(serialized, protocol=pickle.HIGHEST_PROTOCOL))
                except OSError:  # a cache that cannot be written: compiled again next time
                    pass
            nrt_object[:] = [serialized[2][0]]  # its object code, for a run image (quadform.runimage)
            rtsys._library = library
            rtsys._init = True
    except Exception:  # noqa: BLE001 - an optimisation only
        rtsys.initialize(ctx)


# -- trampolines -----------------------------------------------------------------------------
_trampolines: dict[tuple[Callable, str, str], Callable] = {}
#: bump when the generated trampolines change meaning (it is in their source, hence in the stamp)
TRAMPOLINE_VERSION = 3


def trampoline(fn: Callable, layout: str, ptype: Any = None) -> Callable:
    """The trampoline of kernel ``fn`` for ``layout`` (one letter per kernel argument: ``f`` a
    float passed through, ``v`` a view read from the call's table, ``s`` a float read through
    the call's table, ``P`` the parameters).

    ``tramp(f_1, ..., f_k, T, P)`` runs ``fn`` with its floats, ``P`` and, for each ``v`` or
    ``s`` in order, the next two int64 (a, n) at address ``T``: for ``v`` the float64 array of
    ``n`` elements at address ``a`` (``quadform.kcall.view_at``: no reference counting), for
    ``s`` the float64 at ``a`` (a scalar input: the loop then calls every kernel of a diagram
    with the same argument types, ``quadform.schedule``). The loop passes a handful of values
    instead of every view's fields; the kernel is compiled into the trampoline (both cached
    together by ``address``).

    With ``ptype`` (the numba type of the parameters) the last argument is instead the address
    of the parameters pinned by ``quadform.pinned.pack``, read back in the trampoline
    (``params_at``): ``tramp(f_1, ..., f_k, T, Pa)``, every argument a number. The type is in the
    generated source (so in its cache stamp) and in the module's globals.

    The kernel's body is the trampoline's own (``_transplanted``: its source, the arguments
    bound first, in a module with the kernel module's globals), not inlined by numba: numba's IR
    inlining copies the whole scope once per basic block (``copy.deepcopy``), ~1.7 s of the
    proposed controller's cold compile. A kernel that does not fit (other argument kinds, names
    of ours) is inlined by numba as before (``numba.njit(inline="always")``)."""
    ptag = "" if ptype is None else type_tag((ptype,))
    key = (fn, layout, ptag)
    with _lock:
        got = _trampolines.get(key)
        if got is not None:
            return got
        name = f"{fn.__module__}.{fn.__qualname__}"
        kname = "kernel_" + "".join(c if c.isalnum() else "_" for c in fn.__qualname__)
        # named by the kernel's source file's contents: generated once, not parsed in every process
        origin = source_file(fn)
        digest = hashlib.sha256(Path(origin).read_bytes()).hexdigest() if origin else ""
        tag = hashlib.sha256(f"{name}|{layout}|{ptag}|{TRAMPOLINE_VERSION}|{digest}".encode()).hexdigest()[:20]
        path = _kernel_dir() / f"qft_{tag}.py"
        if not path.is_file():
            write_source(path, _transplanted(fn, layout, ptype, ptag) or _inlining(fn, kname, layout, ptype, ptag))
        modname = f"quadform_trampoline_{tag}"
        spec = importlib.util.spec_from_file_location(modname, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[modname] = module  # numba's cached code names its module (its environment)
        import numba

        from .ccall import load_f64, load_i64
        from .kcall import view_at
        from .pinned import params_at

        # the kernel module's names (what its transplanted body reads), then ours
        module.__dict__.update((k, v) for k, v in fn.__globals__.items() if not k.startswith("__"))
        module.__dict__.update(qf_view_at=view_at, qf_load_i64=load_i64, qf_load_f64=load_f64, qf_params_at=params_at,
                               qf_PTY=ptype)
        spec.loader.exec_module(module)
        if kname in module.tramp.__code__.co_names:  # a kernel inlined by numba (numba IR): one
            module.__dict__[kname] = numba.njit(inline="always")(fn)  # function, the views built in it
        module.tramp.__quadform_kernel__ = label(fn, layout)
        _trampolines[key] = module.tramp
        return module.tramp


#: the names a trampoline adds to its module (a kernel using one of them is inlined by numba)
_OURS = ("qf_view_at", "qf_load_i64", "qf_load_f64", "qf_params_at", "qf_PTY", "qf_T", "qf_Pa", "qf_P")


def _header(fn: Callable, layout: str, ptype: Any, ptag: str, how: str) -> list[str]:
    return [f"# generated by quadform.kernelcache (v{TRAMPOLINE_VERSION}): the trampoline of "
            f"{fn.__module__}.{fn.__qualname__} for the layout {layout!r}, {how} (do not edit)",
            *([] if ptype is None else [f"# parameters pinned (quadform.pinned), qf_PTY: {ptype} (tag {ptag})"])]


def _arguments(layout: str, ptype: Any) -> tuple[list[str], list[str]]:
    """The trampoline's arguments and the expression of each kernel argument."""
    floats, exprs, e = [], [], 0
    for c in layout:
        if c == "f":
            floats.append(f"qf_f{len(floats)}")
            exprs.append(floats[-1])
        elif c == "v":
            exprs.append(f"qf_view_at(qf_load_i64(qf_T + {16 * e}), qf_load_i64(qf_T + {16 * e + 8}))")
            e += 1
        elif c == "s":  # a float the table points to (a scalar port's place in S)
            exprs.append(f"qf_load_f64(qf_load_i64(qf_T + {16 * e}))")
            e += 1
        else:
            exprs.append("qf_P" if ptype is None else "qf_params_at(qf_Pa, qf_PTY)")
    return [*floats, "qf_T", "qf_P" if ptype is None else "qf_Pa"], exprs


def _transplanted(fn: Callable, layout: str, ptype: Any, ptag: str) -> str | None:
    """The trampoline's source with the kernel's body as its own, or None if it does not fit."""
    import ast
    import textwrap

    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError):
        return None
    fdef = tree.body[0] if len(tree.body) == 1 else None
    if not isinstance(fdef, ast.FunctionDef):
        return None
    a = fdef.args
    code = fn.__code__
    if (a.posonlyargs or a.vararg or a.kwonlyargs or a.kwarg or a.defaults or len(a.args) != len(layout)
            or set(_OURS) & {*code.co_names, *code.co_varnames}
            or any(n.startswith("qf_f") for n in (*code.co_names, *code.co_varnames))):
        return None
    params, exprs = _arguments(layout, ptype)
    binds = [f"    {arg.arg} = {x}" for arg, x in zip(a.args, exprs)]
    body = textwrap.indent(ast.unparse(ast.Module(body=fdef.body, type_ignores=[])), "    ")
    return "\n".join([*_header(fn, layout, ptype, ptag, "the kernel's body transplanted"),
                      f"# from {fn.__module__}, line {code.co_firstlineno} (no path: the stamp hashes this text)", "", "",
                      f"def tramp({', '.join(params)}):", *binds, body, ""])


def _inlining(fn: Callable, kname: str, layout: str, ptype: Any, ptag: str) -> str:
    """The trampoline's source calling the kernel, which numba inlines (``inline="always"``)."""
    params, exprs = _arguments(layout, ptype)
    return "\n".join([*_header(fn, layout, ptype, ptag, "the kernel inlined"), "", "",
                      f"def tramp({', '.join(params)}):", f"    return {kname}({', '.join(exprs)})", ""])


def write_source(path: Path, text: str) -> Path:
    """``path`` holding ``text`` (a generated module), written atomically if it does not already:
    concurrent processes write the same bytes."""
    if not path.exists() or path.read_text() != text:
        write_atomic(path, text.encode())
    return path


def write_atomic(path: Path, data: bytes) -> None:
    """``path`` holding ``data``, through a temporary file and a rename (no reader sees half of it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{threading.get_ident()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _kernel_dir() -> Path:
    from .compiled import cache_dir

    return cache_dir() / "kernels"  # (where="kernels" of cache_for)
