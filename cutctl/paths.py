"""Where the project's shipped assets live, in a checkout and in an installed wheel.

``robots/`` (scalpel, phantom, tissue and robot configuration) and
``trajectories/`` (nominal contour, demonstrations, example) are kept at the top
of the repository, next to the ``cutctl`` package, as the sources. A wheel
(``pip install .``) carries copies of both as package data under
``cutctl/assets/`` (``setup.py`` copies them at build time), so an installed
cutctl works from any directory; they are found with :mod:`importlib.resources`.
An editable install or a plain checkout has no ``cutctl/assets/`` and reads the
top-level folders themselves. ``CUTCTL_ROOT`` points at another checkout and
takes precedence over both. The human reference data always ships inside the
package (``cutctl/data``).
"""

from __future__ import annotations

import os
import site
from importlib.resources import files
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
ASSET_DIRS = ("robots", "trajectories")  # top-level source folders shipped in the wheel


def asset_dir(name: str) -> Path:
    """Directory of the shipped asset folder ``name`` ("robots" or "trajectories").

    Order: ``$CUTCTL_ROOT/name``; the wheel's ``cutctl/assets/name``; the checkout's
    top-level ``name`` next to the package.
    """
    if name not in ASSET_DIRS:
        raise ValueError(f"unknown asset folder {name!r}")
    root = os.environ.get("CUTCTL_ROOT")
    if root:
        return Path(root).resolve() / name
    packaged = files("cutctl").joinpath("assets", name)
    if packaged.is_dir():
        return Path(str(packaged))
    return PACKAGE_DIR.parent / name


ROBOTS_DIR = asset_dir("robots")
TRAJECTORIES_DIR = asset_dir("trajectories")
PROJECT_ROOT = ROBOTS_DIR.parent  # the checkout (or the wheel's cutctl/assets)
DATA_DIR = PACKAGE_DIR / "data"
HUMAN_EXCISIONS_PATH = DATA_DIR / "human_excisions.npz"


def example_robot_data_dir() -> Path:
    """Directory ``.../share/example-robot-data/robots`` of the installed package.

    Raises:
        FileNotFoundError: example-robot-data is not installed.
    """
    candidates = [Path(p) for p in site.getsitepackages()]
    candidates.append(Path(site.getusersitepackages()))
    for base in candidates:
        robots = base / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if robots.is_dir():
            return robots
    raise FileNotFoundError("example-robot-data is not installed (pip install example-robot-data)")


def panda_urdf_path() -> Path:
    """The Panda URDF (with simplified collision geometry) from example-robot-data."""
    return example_robot_data_dir() / "panda_description" / "urdf" / "panda_collision.urdf"
