"""numba's environments loaded from its cache without importing numba's own modules for them.

Every function numba compiles has an *environment* (``numba.core.environment.Environment``): its
module's globals and the constants its code boxes. numba's cache pickles it as (module name,
constants, name), and loading rebuilds it with the module imported (``_rebuild_env``). Machine
code compiled in nopython mode reads only the constants (``EnvironmentManager.read_const``); the
globals serve object mode (numba's ``pylowering``), ``Environment.can_cache`` and
``__reduce__`` (``__name__`` only), and a later compile of the same function in the process
(``Environment.from_fndesc`` takes the one already there).

IV-A's cached trampolines call helpers that numba defines in its own modules (``ndarray.reshape``'s
``normalize_reshape_value`` in ``numba.np.arrayobj``, ``np.dot``'s checks in ``numba.np.linalg``),
and loading them imported those modules for their globals alone: ~40 ms of module code on its
own (``numba.np.arrayobj`` pulls in numba's string support), 15-30 ms of a fresh process's
``quadform run paper_iv_a`` (~0.5-0.6 s; some of it is imported anyway), and nothing of it used.

``deferring()``, around a cache load (``quadform.kernelcache.load_cached``), gives an environment
of a module of numba's that is not imported yet the globals ``{"__name__": module}``: what
nopython code and a cache write read. ``complete()``, called before anything compiles
(``quadform.compiled._prepare_compile``), imports those modules and fills in their globals, so a
compile finds each environment as numba would have built it. Environments of any other module
(a kernel's own, e.g. ``quadform_blocks.proposed``) are rebuilt by numba as before.
"""
from __future__ import annotations

import contextlib
import importlib
import sys
import threading
import weakref
from typing import Any, Iterator

_lock = threading.Lock()
#: environments built with a module name only, waiting for ``complete``: env name -> (weak ref, module)
_deferred: dict[str, tuple[weakref.ref, str]] = {}
_original: list[Any] = []  # numba's _rebuild_env, once deferring() ran
_completed = [False]  # True once complete() ran: from then on numba rebuilds every environment itself


def deferrable(modname: Any) -> bool:
    """An environment of ``modname`` can wait: one of numba's own modules, not imported yet."""
    return isinstance(modname, str) and modname.startswith("numba.") and modname not in sys.modules


def _rebuild_env(modname: Any, consts: Any, env_name: str) -> Any:
    """``numba.core.environment._rebuild_env``, but an environment of ``deferrable(modname)`` is
    built with the globals ``{"__name__": modname}`` and filled in by ``complete``."""
    from numba.core import environment

    if _completed[0] or not deferrable(modname):
        return _original[0](modname, consts, env_name)
    env = environment.lookup_environment(env_name)
    if env is not None:
        return env
    env = environment.Environment({"__name__": modname})
    env.consts[:] = consts
    env.env_name = env_name
    environment.Environment._memo[env_name] = env
    with _lock:
        _deferred[env_name] = (weakref.ref(env), modname)
    return env


@contextlib.contextmanager
def deferring() -> Iterator[None]:
    """Unpickle numba's cache with the environments of numba's own modules deferred (see above).

    The caller holds numba's compiler lock (no compile, no other load meanwhile)."""
    from numba.core import environment

    if _completed[0]:
        yield
        return
    if not _original:
        _original.append(environment._rebuild_env)
    environment._rebuild_env = _rebuild_env  # pickle finds the function by module and name
    try:
        yield
    finally:
        environment._rebuild_env = _original[0]


def complete() -> int:
    """Import the modules of the deferred environments and fill in their globals (before a
    compile); from then on numba rebuilds environments itself. Returns how many were filled in."""
    with _lock:
        _completed[0] = True
        pending = list(_deferred.values())
        _deferred.clear()
    done = 0
    for ref, modname in pending:
        env = ref()
        if env is not None:
            env.globals.update(importlib.import_module(modname).__dict__)
            done += 1
    return done


def pending() -> dict[str, str]:
    """The deferred environments still alive: env name -> module name (tests, diagnostics)."""
    with _lock:
        return {name: mod for name, (ref, mod) in _deferred.items() if ref() is not None}
