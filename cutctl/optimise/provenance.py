"""SHA-256 digests of the inputs a trial reads, for the journal headers of bo and sweep.

A journal may only be resumed by a run with the same inputs. The trial settings
name the behaviour model and the nominal by path (None = the shipped default),
which does not notice a file edited between a killed run and its resume, so the
header also records, as hex SHA-256 digests (:func:`input_digests`):

- ``behaviour_model_sha256``: the bytes of the behaviour model file (``--model``,
  else the shipped ``cutctl/data/behaviour_model.json``);
- ``nominal_sha256``: the bytes of the ``--nominal`` file; without one, the
  default nominal excision's ``t``, ``position`` and ``quaternion`` arrays
  (:func:`arrays_sha256`);
- ``force_model_settings_sha256``: ``ForceModelSettings.to_json()`` of
  ``robots/force_model.toml`` as canonical JSON (:func:`json_sha256`);
- ``human_data_sha256``: the bytes of ``cutctl/data/human_excisions.npz`` (the
  z-scores, subject and expert objectives);
- ``robot_config_sha256``: the bytes of the execution's configuration files,
  ``robots/scalpel.toml``, ``scene.toml``, ``tissue.toml``, ``realism.toml`` and
  ``panda_dynamics.toml`` (scalpel geometry, phantom placement and home, tissue
  parameters, the realism profiles and the identified Panda of the lab plant), and
  the cutctl version. The realism profile a run uses is in its trial settings. A
  ``--scene FILE`` takes the place of ``scene.toml`` (its bytes are hashed instead),
  a ``--tissue-config FILE`` that of ``tissue.toml``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cutctl.files import file_sha256, json_sha256

if TYPE_CHECKING:
    from cutctl.optimise.trial import TrialSettings

NOMINAL_KEYS = ("t", "position", "quaternion")


def arrays_sha256(arrays: Mapping[str, np.ndarray]) -> str:
    """Hex SHA-256 of named arrays: each key, dtype, shape and C-order bytes, keys sorted."""
    digest = hashlib.sha256()
    for key in sorted(arrays):
        array = np.ascontiguousarray(arrays[key])
        digest.update(f"{key}|{array.dtype.str}|{array.shape}|".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def input_digests(settings: TrialSettings) -> dict[str, str]:
    """Digests of everything a trial reads besides (rho, seed) and its options (see above).

    Args:
        settings: The trial settings (model and nominal paths, None for the defaults).

    Returns:
        The digests, keyed as in the module docstring.

    Raises:
        InputError: A file cannot be read, or the force-model settings are invalid.
    """
    # The skill and force packages are imported here, not at module level: the
    # ``cutctl`` parser imports this package and must stay light.
    from cutctl.forces.settings import default_settings
    from cutctl.paths import HUMAN_EXCISIONS_PATH
    from cutctl.skill.model import default_model_path

    model = Path(settings.model) if settings.model is not None else default_model_path()
    return {
        "behaviour_model_sha256": file_sha256(model, "behaviour model"),
        "nominal_sha256": _nominal_sha256(settings.nominal),
        "force_model_settings_sha256": json_sha256(default_settings().to_json()),
        "human_data_sha256": file_sha256(HUMAN_EXCISIONS_PATH, "human reference data"),
        "robot_config_sha256": _robot_config_sha256(
            settings.scene, dict(settings.execute_options).get("tissue_config")),
    }


ROBOT_CONFIG_FILES = ("scalpel.toml", "scene.toml", "tissue.toml", "realism.toml",
                      "panda_dynamics.toml")


def _robot_config_sha256(scene_file: str | None = None, tissue_file: str | None = None) -> str:
    """Digest of the robot configuration; ``scene_file`` (``--scene``) replaces scene.toml,
    ``tissue_file`` (``--tissue-config``) tissue.toml."""
    from cutctl import __version__
    from cutctl.paths import ROBOTS_DIR

    parts = {name: file_sha256(ROBOTS_DIR / name, "robot configuration")
             for name in ROBOT_CONFIG_FILES}
    if scene_file is not None:
        parts["scene.toml"] = file_sha256(scene_file, "scene")
    if tissue_file is not None:  # --tissue-config replaces robots/tissue.toml
        parts["tissue.toml"] = file_sha256(tissue_file, "tissue configuration")
    parts["cutctl_version"] = __version__
    return json_sha256(parts)


def _nominal_sha256(path: str | None) -> str:
    if path is not None:
        return file_sha256(path, "nominal")
    from cutctl.skill.generate import resolve_nominal

    nominal = resolve_nominal(None).trajectory
    return arrays_sha256({key: getattr(nominal, key) for key in NOMINAL_KEYS})
