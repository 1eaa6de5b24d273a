"""Machine code to ship in a wheel: ``python -m quadform.precompile OUT SCENARIO [SCENARIO ...]``.

A first run compiles the loop of its diagram and the trampolines of its kernels (numba: about
10 s for Section IV-A). This compiles them ahead, for the given scenarios (names of shipped
scenarios or files): in a child process with an empty cache and ``NUMBA_CPU_NAME=generic`` (code
any CPU of this platform runs), it builds each scenario's compiled run, then copies numba's
cache files into ``OUT`` (``kernels/`` and ``__pycache__/``, as in ``$QUADFORM_CACHE``) with a
``manifest.json``: the numba version and codegen tuple they were compiled for, the scenarios;
and the run images of the same code with the memo of parameter types (``images/``,
``paramtypes_*.pkl``: ``quadform.runimage``, a first run without numba).

A process whose own cache misses looks there before it compiles
(``quadform.kernelcache.shipped``: the package's ``quadform/precompiled``, or the folders of
``$QUADFORM_PRECOMPILED``). Nothing is trusted beyond numba's own checks: the index names and
stamps hash the sources' contents, the keys hold the signature and the bytecode, so a shipped
entry is used only for the very code it was compiled from. The wheel's build runs this
(``setup.py``) when it can import quadform's dependencies, e.g.
``pip wheel --no-build-isolation .``.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Sequence

from .kernelcache import MANIFEST, SHIPPED_ENV

#: the cache sub-folders whose numba files are shipped (trampolines; loops)
FOLDERS = ("kernels", "__pycache__")


def precompile(out: str | Path, scenarios: Sequence[str]) -> dict:
    """Compile what ``scenarios`` need into ``out`` (see the module docstring); the manifest."""
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="quadform-precompile-") as tmp:
        env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CPU_FEATURES", "NUMBA_DISABLE_JIT")}
        # QUADFORM_RUN_IMAGE=generic: the run images of this generic code written too (quadform.runimage)
        env.update(NUMBA_CPU_NAME="generic", QUADFORM_CACHE=tmp, QUADFORM_RUN_IMAGE="generic", **{SHIPPED_ENV: ""})
        proc = subprocess.run([sys.executable, "-m", "quadform.precompile", "--child", *scenarios],
                              env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"precompiling {', '.join(scenarios)} failed:\n{proc.stderr.strip()}")
        manifest = json.loads(proc.stdout.strip().splitlines()[-1])
        files = 0
        for folder in FOLDERS:
            shutil.rmtree(out / folder, ignore_errors=True)  # nothing of an earlier build (setuptools reuses build/)
            (out / folder).mkdir(parents=True)
            for f in sorted((Path(tmp) / folder).glob("*.nb[ic]")):
                shutil.copyfile(f, out / folder / f.name)
                files += 1
        # the run images and the memo of parameter types: a first run that imports no numba
        shutil.rmtree(out / "images", ignore_errors=True)
        (out / "images").mkdir()
        images = sorted((Path(tmp) / "images").glob("run_*.pkl"))
        for f in [*images, *sorted(Path(tmp).glob("paramtypes_*.pkl"))]:
            shutil.copyfile(f, out / f.relative_to(tmp))
    manifest["files"] = files
    manifest["images"] = len(images)
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


def _child(scenarios: Sequence[str]) -> dict:
    """In the child: each scenario's compiled run built (compiled into the empty cache)."""
    import numba
    import numpy as np
    from numba.core.registry import cpu_target

    from . import kernelcache
    from .compiled import CompiledRun, why_not
    from .scenario import load_scenario

    for name in scenarios:
        sim = load_scenario(name).simulator([])
        reason = why_not(sim)
        if reason is not None:
            raise SystemExit(f"error: {name}: the compiled path does not run it: {reason}")
        CompiledRun(sim)
    magic = cpu_target.target_context.codegen().magic_tuple()
    return {"numba": numba.__version__, "numpy": np.__version__, "python": sys.version.split()[0],
            "magic": list(magic), "scenarios": list(scenarios), "kernels_compiled": kernelcache.stats["compiled"]}


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["--child"]:
        print(json.dumps(_child(args[1:])))
        return 0
    if len(args) < 2 or args[0].startswith("-"):
        print("usage: python -m quadform.precompile OUT SCENARIO [SCENARIO ...]", file=sys.stderr)
        return 2
    m = precompile(args[0], args[1:])
    print(f"{m['files']} cache files and {m['images']} run images for {', '.join(m['scenarios'])} in {args[0]} "
          f"(numba {m['numba']}, {m['magic'][1]} CPU)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
