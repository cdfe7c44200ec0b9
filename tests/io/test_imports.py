"""Start-up: each command imports only what it uses (the set of modules, not a timing).

Each case runs ``cutctl.cli.main(argv)`` in a fresh interpreter and reads the names in
``sys.modules`` afterwards.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cutctl.cli import COMMANDS
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.trajectory import Trajectory, load_trajectory, save_trajectory

# Packages that only some commands need: the optimiser (scipy.optimize), the force model
# (sklearn, hmmlearn), the Ray backend, the mink IK backend and the plots.
HEAVY = ("scipy.optimize", "sklearn", "hmmlearn", "ray", "mink", "matplotlib")
# The simulation chain: none of it is needed to print a command's help.
CHAIN = ("numpy", "scipy", "mujoco", "pinocchio", "ruckig")

_PROBE = """
import json, sys
from cutctl.cli import main
try:
    code = main(json.loads(sys.argv[1]))
except SystemExit as exc:  # --help
    code = exc.code or 0
print()
print("MODULES " + json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def loaded_modules(argv: list[str], cwd: Path) -> tuple[int, set[str]]:
    """(exit code, top-level and dotted names in sys.modules) after ``cutctl argv``."""
    done = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv)], cwd=cwd,
                          capture_output=True, text=True, check=True)
    marked = [line for line in done.stdout.splitlines() if line.startswith("MODULES ")]
    result = json.loads(marked[-1][len("MODULES "):])
    return int(result["code"]), set(result["modules"])


def _save_short_example(directory: Path) -> None:
    """The example's first 0.3 s (a few seconds with approach and retract) as short.npz."""
    example = load_trajectory(TRAJECTORIES_DIR / "example.npz")
    short = Trajectory(t=example.t[:31], position=example.position[:31],
                       quaternion=example.quaternion[:31], rho=None, seed=None)
    save_trajectory(directory / "short.npz", short)


def loaded(modules: set[str], package: str) -> bool:
    return package in modules or any(name.startswith(package + ".") for name in modules)


@pytest.mark.parametrize("argv", [["--help"]] + [[name, "--help"] for name in COMMANDS])
def test_help_imports_none_of_the_heavy_packages(argv: list[str], tmp_path: Path) -> None:
    _, modules = loaded_modules(argv, tmp_path)
    assert [p for p in HEAVY if loaded(modules, p)] == []
    if argv == ["--help"]:
        # The top-level help lists the commands by name: none of their modules is loaded.
        assert [p for p in CHAIN if loaded(modules, p)] == []
        assert {m for m in modules if m.startswith("cutctl.")} <= {"cutctl.cli",
                                                                   "cutctl.errors"}


def test_execute_without_plots_imports_none_of_the_heavy_packages(tmp_path: Path) -> None:
    """A short excision (the example's first 0.3 s, a few seconds with approach and
    retract) executed end to end with the Pinocchio IK and no plots."""
    _save_short_example(tmp_path)
    code, modules = loaded_modules(["execute", "short.npz", "--out", "run", "--no-plots",
                                    "--quiet", "--ik", "pinocchio"], tmp_path)
    assert code == 0
    with np.load(tmp_path / "run" / "log.npz") as log:
        assert "q" in log.files and "force" in log.files  # it did simulate
    assert loaded(modules, "cutctl.sim.loop") and loaded(modules, "pinocchio")
    assert [p for p in HEAVY if loaded(modules, p)] == []
    # No scipy at all: the path splines (cutctl.motion.splines), the rotations
    # (cutctl.spatial), the lab phantom's field and the compiled IK step are numpy or C.
    assert not loaded(modules, "scipy")
    assert not loaded(modules, "cutctl.render") and not loaded(modules, "cutctl.forces")
    # The report's medians and percentiles (IK solve times, margins, loop timing) are
    # cutctl.stats: np.median / np.percentile / np.unique import numpy.ma (~20 ms).
    assert not loaded(modules, "numpy.ma")


def test_execute_with_plots_imports_no_matplotlib(tmp_path: Path) -> None:
    """No matplotlib and no Pillow in the command's own process: the figures are drawn
    (matplotlib) by the forked figure worker (cutctl.execute.figure_worker), the strip
    by the keyframe worker (cutctl.execute.keyframe_worker)."""
    _save_short_example(tmp_path)
    code, modules = loaded_modules(["execute", "short.npz", "--out", "run", "--quiet"],
                                   tmp_path)
    assert code == 0
    assert (tmp_path / "run" / "blade_pose.png").is_file()
    assert (tmp_path / "run" / "keyframes.png").is_file()
    assert not loaded(modules, "matplotlib")
    assert not loaded(modules, "PIL")
    assert not loaded(modules, "numpy.ma")
    assert [p for p in HEAVY if loaded(modules, p)] == []


def test_check_imports_no_mujoco(tmp_path: Path) -> None:
    """A dry run with the Pinocchio IK needs no MuJoCo scene."""
    _save_short_example(tmp_path)
    code, modules = loaded_modules(["check", "short.npz", "--out", "run", "--quiet"],
                                   tmp_path)
    assert code == 0
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    assert report["status"] == "ok" and "ik" in report
    assert loaded(modules, "pinocchio") and not loaded(modules, "mujoco")
