"""numba's and llvmlite's versions without importing them (the caches' keys name them).

``numba.__version__`` comes from ``numba/_version.py``, a file of versioneer's that imports only
``json``; loaded here on its own (a few hundred microseconds, where ``import numba`` takes
~0.1-0.25 s and ``importlib.metadata`` ~20-50 ms). The same string either way: once numba is
imported, its own attribute is used.
"""
from __future__ import annotations

import functools
import importlib.util
import sys


def _from_file(package: str) -> str:
    mod = sys.modules.get(package)
    if mod is not None and isinstance(getattr(mod, "__version__", None), str):
        return mod.__version__
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(f"{package} is not installed")
    where = f"{list(spec.submodule_search_locations)[0]}/_version.py"
    vspec = importlib.util.spec_from_file_location(f"_quadform_version_of_{package}", where)
    if vspec is None or vspec.loader is None:
        raise ImportError(f"{package} has no _version.py")
    module = importlib.util.module_from_spec(vspec)
    vspec.loader.exec_module(module)
    got = module.get_versions()["version"]
    if not isinstance(got, str):
        raise ImportError(f"{package}'s _version.py gives no version")
    return got


@functools.cache
def numba() -> str:
    """``numba.__version__``."""
    return _from_file("numba")


@functools.cache
def llvmlite() -> str:
    """``llvmlite.__version__``."""
    return _from_file("llvmlite")
