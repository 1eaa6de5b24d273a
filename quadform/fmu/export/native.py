"""A block's kernel as native object code: a numba ``cfunc`` per kernel function, emitted by llvmlite.

Each kernel function (``output``, ``derivatives``) gets a C entry point with pointer arguments only::

    int32 entry(double t, double *x, double *<input_1> ..., double *ps, double *<array_1> ...,
                double *<output_1> ..., double *dx)

``ps`` holds the float scalars of the kernel's ``params`` (``Layout.scalars``), each float array
of ``params`` has its own pointer (``Layout.arrays``); int and bool constants are structural
(array sizes, choices) and are compiled in. The wrapper rebuilds ``params`` (the same namedtuple
class) from them and calls the kernel, so the object code is the kernel's own arithmetic.

The object is emitted position-independent for the host CPU family (generic x86-64 features, no
fast-math) with every symbol hidden: the FMU's library exports only its FMI functions. What the
object still needs from outside (CPython and numba-runtime functions on its error paths, two
numba helpers, libm) is answered by ``fmus/common/native_rt.c`` and ``-lm``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ...errors import QuadformError
from ...kernel import port_arguments


@dataclass(frozen=True)
class Layout:
    """How the kernel's ``params`` are passed: float scalars in ``ps``, one pointer per array."""

    fields: tuple[str, ...]  # the params' field names ("" for a plain tuple)
    scalars: tuple[tuple[int, str, float], ...]  # (index in params, name, value)
    arrays: tuple[tuple[int, str, np.ndarray], ...]  # (index, name, value)
    constants: tuple[tuple[int, Any], ...]  # (index, int or bool value) compiled in
    params_type: type


def params_layout(params: Any, where: str) -> Layout:
    """Split a kernel's ``params`` into scalars, arrays and structural constants (or QuadformError)."""
    fields = tuple(getattr(params, "_fields", ()))
    scalars, arrays, constants = [], [], []
    for i, v in enumerate(params):
        name = fields[i] if fields else f"P{i}"
        if isinstance(v, (bool, np.bool_)):
            constants.append((i, bool(v)))
        elif isinstance(v, (int, np.integer)):
            constants.append((i, int(v)))
        elif isinstance(v, (float, np.floating)):
            scalars.append((i, name, float(v)))
        elif isinstance(v, np.ndarray) and v.dtype == np.float64 and v.ndim >= 1:
            arrays.append((i, name, np.ascontiguousarray(v)))
        else:
            raise QuadformError(f"{where}: kernel parameter {name!r} is a {type(v).__name__}; an exported FMU "
                                "takes floats, ints, bools and float64 arrays")
    return Layout(fields, tuple(scalars), tuple(arrays), tuple(constants), type(params))


def entry_source(name: str, fn_name: str, block: Any, layout: Layout, what: str, fused: bool, nx: int) -> tuple[str, int]:
    """Python source of the cfunc wrapper ``name`` for kernel function ``what``; (source, number of pointer args)."""
    ins, outs = port_arguments([q.name for q in block.inputs], [q.name for q in block.outputs])
    args, body = ["t", "x_p"], [f"    x = carray(x_p, ({nx},))"]
    for a, q in zip(ins, block.inputs):
        args.append(f"in_{a}")
        body.append(f"    {a} = in_{a}[0]" if q.shape == () else f"    {a} = carray(in_{a}, {tuple(q.shape)})")
    args.append("ps")
    values: dict[int, str] = {i: f"ps[{k}]" for k, (i, _, _) in enumerate(layout.scalars)}
    for i, nm, v in layout.arrays:
        args.append(f"pa_{i}")
        values[i] = f"carray(pa_{i}, {tuple(v.shape)})"
    values.update({i: repr(c) for i, c in layout.constants})
    items = ", ".join(values[i] for i in range(len(values)))
    body.append(f"    P = _P({items})" if layout.fields else f"    P = ({items}{',' if len(values) == 1 else ''})")
    call = ["t", "x", *ins, "P"]
    if what == "output":
        for a, q in zip(outs, block.outputs):
            args.append(f"out_{a}")
            body.append(f"    {a} = carray(out_{a}, ({q.size},))")
        call += list(outs)
        if fused:
            call.append("dx")
    else:
        call.append("dx")
    if what == "derivatives" or fused:
        args.append("dx_p")
        body.append(f"    dx = carray(dx_p, ({nx},))")
    body.append(f"    return {fn_name}({', '.join(call)})")
    return f"def {name}({', '.join(args)}):\n" + "\n".join(body) + "\n", len(args) - 1


@dataclass
class NativeKernel:
    """The object code of a block's kernel functions and their C entry-point names."""

    object_code: bytes
    entries: dict[str, str]  # kernel function kind -> C symbol
    undefined: tuple[str, ...]  # external symbols the object references


def compile_kernel(block: Any, kernel: Any, layout: Layout, where: str) -> NativeKernel:
    """numba-compile ``kernel``'s output (and derivatives) as cfuncs and emit one object file."""
    import llvmlite.binding as llvm
    from numba import carray, cfunc, njit, types

    from ...compiled import _register_jitables

    _register_jitables()
    nx = block.n_states if not block.is_discrete else 0
    ns: dict[str, Any] = {"carray": carray, "_P": layout.params_type}
    wanted: list[tuple[str, Callable]] = [("output", kernel.output)]
    if kernel.derivatives is not None and not kernel.fused:
        wanted.append(("derivatives", kernel.derivatives))
    funcs = []
    ptr = types.CPointer(types.float64)
    for what, fn in wanted:
        ns[f"_k_{what}"] = njit(fn, error_model="numpy")
        src, nptr = entry_source(f"qf_entry_{what}", f"_k_{what}", block, layout, what, kernel.fused, nx)
        exec(compile(src, f"<quadform export {where} {what}>", "exec"), ns)
        try:
            cf = cfunc(types.int32(types.float64, *[ptr] * nptr), nopython=True, error_model="numpy")(ns[f"qf_entry_{what}"])
        except Exception as e:  # a numba typing error: the kernel is not compilable this way
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise QuadformError(f"{where}: its {what} kernel does not compile to native code: {first}") from None
        funcs.append((what, cf))
    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    modules = []
    for _, cf in funcs:
        modules.append(llvm.parse_assembly(cf._library.get_llvm_str()))
    mod = modules[0]
    for other in modules[1:]:
        mod.link_in(other, preserve=False)
    entries = {}
    for what, cf in funcs:  # numba's mangled names hold dots: give the entry points C names
        fn = mod.get_function(cf.native_name)
        fn.name = entries[what] = f"qf_kernel_{what}"
    for gv in [*mod.functions, *mod.global_variables]:
        if not gv.is_declaration and gv.linkage.name not in ("internal", "private"):
            gv.visibility = "hidden"
    mod.verify()
    target = llvm.Target.from_triple(llvm.get_process_triple())
    tm = target.create_target_machine(cpu="x86-64" if llvm.get_process_triple().startswith("x86_64") else "",
                                      features="", opt=3, reloc="pic", codemodel="default")
    obj = tm.emit_object(mod)
    undefined = tuple(sorted(fn.name for fn in mod.functions if fn.is_declaration and not fn.name.startswith("llvm.")))
    return NativeKernel(obj, entries, undefined)
