"""The backend factory: a name ("pinocchio" | "mink") to an :class:`IKBackend`.

Kept apart from :mod:`cutctl.ik.base` (the interface both backends import) so that
no module of the package imports one that imports it back.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cutctl.errors import InputError
from cutctl.ik.base import BACKEND_NAMES, IKBackend, IKSettings

if TYPE_CHECKING:
    from cutctl.robot.panda import PandaModel
    from cutctl.robot.scene import Scene


def make_backend(name: str, panda: PandaModel | None = None, scene: Scene | None = None,
                 settings: IKSettings | None = None) -> IKBackend:
    """Build an IK backend by name.

    Args:
        name: "pinocchio" (Pinocchio kinematics + direct QP; ``settings.solver`` picks
            daqp or osqp) or "mink" (mink on the MuJoCo scene).
        panda: Pinocchio model (default: :func:`cutctl.robot.panda.load_panda_model`).
        scene: MuJoCo scene, for "mink" (default: :func:`cutctl.robot.scene.build_scene`).
        settings: Tuning (default: :class:`IKSettings`).

    Raises:
        InputError: Unknown backend name.
    """
    settings = settings or IKSettings()
    if name not in BACKEND_NAMES:
        raise InputError(f"unknown IK backend {name!r} (choose from {', '.join(BACKEND_NAMES)})")
    if panda is None:
        from cutctl.robot.panda import load_panda_model
        panda = load_panda_model()
    if name == "pinocchio":
        from cutctl.ik.pinocchio_qp import PinocchioQPBackend
        return PinocchioQPBackend(panda, settings)
    if scene is None:
        from cutctl.robot.scene import build_scene
        scene = build_scene()
    from cutctl.ik.mink_backend import MinkBackend
    return MinkBackend(scene, panda, settings)
