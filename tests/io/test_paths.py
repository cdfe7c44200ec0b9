"""Where the shipped assets are found: CUTCTL_ROOT, the wheel's cutctl/assets, the checkout."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cutctl import paths


def test_checkout_assets_are_the_top_level_folders() -> None:
    # This test suite runs from a checkout (editable install): no cutctl/assets there.
    assert not (paths.PACKAGE_DIR / "assets").exists()
    assert paths.ROBOTS_DIR == paths.PACKAGE_DIR.parent / "robots"
    assert (paths.ROBOTS_DIR / "scene.toml").is_file()
    assert (paths.TRAJECTORIES_DIR / "example.npz").is_file()


def test_cutctl_root_takes_precedence(tmp_path: Path) -> None:
    code = ("from cutctl.paths import ROBOTS_DIR, TRAJECTORIES_DIR; "
            "print(ROBOTS_DIR); print(TRAJECTORIES_DIR)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"CUTCTL_ROOT": str(tmp_path), "PATH": "/usr/bin:/bin"}).stdout.split()
    assert [Path(p) for p in out] == [tmp_path.resolve() / "robots",
                                      tmp_path.resolve() / "trajectories"]


def test_unknown_asset_folder_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown asset folder"):
        paths.asset_dir("tools")
