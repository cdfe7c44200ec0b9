"""Build hooks: the asset folders in the wheel, and the compiled simulation loop.

Assets: ship the top-level ``robots/`` and ``trajectories/`` in the wheel.

The folders stay at the top of the repository as the sources (the project's
layout); a regular build copies them into ``cutctl/assets/`` of the wheel, where
:func:`cutctl.paths.asset_dir` finds them with importlib.resources. An editable
install reads the checkout's folders directly, so nothing is copied there.

The compiled loop: ``cutctl/sim/_fastloop.c`` becomes ``cutctl.sim._fastloop``, a plain
shared library (no Python C API, no MuJoCo header: :mod:`cutctl.sim.fastloop` loads it
with ctypes and hands it MuJoCo's functions). ``-ffp-contract=off`` keeps every multiply
and add separate, as in the Python tick it transcribes. It is optional: without a C
compiler the package installs and runs the Python loop.
The IK step after Pinocchio's kinematics (``cutctl/ik/_ik_step.c``) is built the same way.

Everything else is in pyproject.toml.
"""

import shutil
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
ASSET_DIRS = ("robots", "trajectories")


class BuildPyWithAssets(build_py):
    """build_py that also copies the asset folders into the built package."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        target = Path(self.build_lib) / "cutctl" / "assets"
        for name in ASSET_DIRS:
            shutil.copytree(ROOT / name, target / name, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


FAST_LOOP = Extension("cutctl.sim._fastloop", sources=["cutctl/sim/_fastloop.c"],
                      extra_compile_args=["-O2", "-ffp-contract=off", "-std=c11"],
                      libraries=["m"], optional=True)
IK_STEP = Extension("cutctl.ik._ik_step", sources=["cutctl/ik/_ik_step.c"],
                    extra_compile_args=["-O2", "-ffp-contract=off", "-std=c11"],
                    libraries=["m"], optional=True)

setup(cmdclass={"build_py": BuildPyWithAssets}, ext_modules=[FAST_LOOP, IK_STEP])
