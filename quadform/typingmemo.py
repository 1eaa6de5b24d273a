"""numba's typing of a call, remembered per (function type, flags, argument types): a cheaper cold compile.

numba's type inference resolves a call such as ``a * b`` or ``x[i]`` by trying, in turn, every
template registered for the function (``operator.mul`` has dozens: the scalar rules, the NumPy
ufunc rules, the ``@overload``s of lists, tuples, strings, ...) until one accepts the argument
types. It does this again for every occurrence, and again on every round of its fixed-point
iteration: compiling the proposed controller's trampoline resolved ~2,500 calls, ~170 of them
distinct, and spent ~0.9 s of its ~2.6 s in it.

``install`` wraps ``numba.core.types.functions.BaseFunction.get_call_type`` so that a call whose
(typing context, target, compile flags, argument types, keyword types) was resolved before returns
the same signature without trying the templates again, and leaves behind what the resolution
left: the implementation key of ``sig.args`` on the function type, which the lowering reads (for
an ``@overload``, e.g. a kernel's helper, the helper compiled with the flags of the compile in
progress: the loop's ``error_model='numpy'`` is not the trampolines'). A template's answer depends
on those only, so the generated code is the same (``tests/engine/test_typingmemo.py`` compares
the LLVM IR of IV-A's trampolines and loop compiled with and without it, and a run's bits). Only successes are remembered: a failed
resolution raises as before, each time.

It is installed before anything is compiled (``quadform.compiled._prepare_compile``) unless
``QUADFORM_TYPING_MEMO=0``; ``stats`` counts the calls answered from it and the resolutions.
"""
from __future__ import annotations

import os
import threading
from typing import Any

ENV = "QUADFORM_TYPING_MEMO"
#: calls answered from the memo / resolved by numba's templates (and remembered)
stats: dict[str, int] = {"hits": 0, "resolved": 0}
_lock = threading.Lock()
_installed: list[Any] = []  # the original get_call_type, once installed
#: id(function type) -> (the function type, {(context, target, flags, args, kws): (signature, implementation key)})
_memo: dict[int, tuple[Any, dict[tuple, Any]]] = {}


def enabled() -> bool:
    return os.environ.get(ENV, "1") != "0"


def install() -> bool:
    """Wrap numba's call resolution (once per process); False if disabled by ``QUADFORM_TYPING_MEMO=0``."""
    if not enabled():
        return False
    with _lock:
        if _installed:
            return True
        from numba.core import targetconfig
        from numba.core.target_extension import get_local_target
        from numba.core.types.functions import BaseFunction

        original = BaseFunction.get_call_type

        def get_call_type(self: Any, context: Any, args: Any, kws: Any) -> Any:
            try:
                key = (context, get_local_target(context), targetconfig.ConfigStack.top_or_none(), tuple(args),
                       tuple(sorted(kws.items())))
                entry = _memo.get(id(self))
                if entry is None or entry[0] is not self:
                    entry = _memo[id(self)] = (self, {})
                hit = entry[1].get(key)
            except TypeError:  # an unhashable type: resolve as numba does
                return original(self, context, args, kws)
            if hit is not None:
                sig, impl = hit
                self._impl_keys[sig.args] = impl  # what the resolution leaves behind, as it left it
                stats["hits"] += 1
                return sig
            sig = original(self, context, args, kws)
            if sig is not None:
                entry[1][key] = sig, self._impl_keys[sig.args]
                stats["resolved"] += 1
            return sig

        get_call_type.__wrapped__ = original  # type: ignore[attr-defined]
        BaseFunction.get_call_type = get_call_type
        _installed.append(original)
        return True
