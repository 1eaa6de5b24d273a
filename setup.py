"""The wheel's build: setuptools as configured in ``pyproject.toml``, plus the shipped machine code.

After the packages are copied into the build folder, ``quadform.precompile`` compiles the loops
and kernel trampolines of the scenarios listed under ``[tool.quadform] precompile`` into
``quadform/precompiled`` (for a generic CPU), so that their first run from the wheel loads
instead of compiling. It runs the built packages themselves, with their entry points, in a
child process of the building interpreter with its own installed packages (numba, numpy, ...;
not pip's isolated build environment, which holds only setuptools): ``pip wheel --no-deps .``
in an environment where quadform's dependencies are installed. Where they are not, the wheel is
built without the folder (first runs then compile, as from a checkout) and the build says so.
``QUADFORM_BUILD_PRECOMPILE=required`` makes that an error, ``=skip`` skips the step.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).parent


class BuildWithPrecompiled(build_py):
    def run(self) -> None:
        super().run()
        mode = os.environ.get("QUADFORM_BUILD_PRECOMPILE", "auto")
        if self.editable_mode or mode == "skip":
            return
        config = tomllib.loads((HERE / "pyproject.toml").read_text())
        scenarios = config["tool"]["quadform"]["precompile"]
        with tempfile.TemporaryDirectory(prefix="quadform-build-") as meta:
            _dist_info(Path(meta), config["project"])  # the built packages' entry points
            # PYTHONPATH replaced: the built packages first, then the interpreter's own site-packages
            env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.abspath(self.build_lib), meta])}
            out = Path(self.build_lib) / "quadform" / "precompiled"
            shutil.rmtree(out, ignore_errors=True)  # no earlier build's folder in a wheel whose precompile fails
            proc = subprocess.run([sys.executable, "-m", "quadform.precompile", str(out), *scenarios], env=env,
                                  capture_output=True, text=True)
        if proc.returncode == 0:
            print(proc.stdout.strip())
        elif mode == "required":
            raise SystemExit(f"quadform.precompile failed:\n{proc.stderr.strip()}")
        else:
            last = (proc.stderr.strip().splitlines() or ["?"])[-1]
            print(f"warning: the wheel ships no precompiled code (quadform.precompile: {last})", file=sys.stderr)


def _dist_info(folder: Path, project: dict) -> None:
    """A ``.dist-info`` with the project's name, version and entry points, found on ``sys.path``."""
    d = folder / f"{project['name']}-{project['version']}.dist-info"
    d.mkdir()
    (d / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n")
    lines = [f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) for group, eps in project["entry-points"].items()]
    (d / "entry_points.txt").write_text("\n".join(lines))


setup(cmdclass={"build_py": BuildWithPrecompiled})
