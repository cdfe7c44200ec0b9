"""A disk cache of the human reference's fits: the 18 HMM fits are computed once per machine.

The human reference (:mod:`cutctl.forces.reference`) fits one HMM per human trial,
``n_restarts`` EM runs each: about 8 s on the 2-core development machine, paid by every
process that needs z-scores (``cutctl features``, ``bo``, each ``sweep`` worker). The
result is a pure function of

* the human data file (its SHA-256),
* the settings that shape a 30 Hz profile's features (rate, window, Maxwell constants,
  HMM fitting: :func:`cutctl.forces.reference.reference_for`'s arguments),
* the code that computes them: the SHA-256 of every source file of ``cutctl/forces``
  and the versions of numpy, scipy, scikit-learn and hmmlearn,

so it is stored under the SHA-256 of all of these, as JSON (the raw model features of
each trial and its :class:`~cutctl.forces.hmm.HmmFit`; never a pickle), and read back
bit for bit (JSON floats round-trip exactly). Any change of data, settings, code or
library gives another key: a stale entry is never read, only left behind.

Where: ``$CUTCTL_CACHE_DIR`` if set (``off`` or empty: no cache), else
``$XDG_CACHE_HOME/cutctl``, else ``~/.cache/cutctl``. Entries are written atomically
(temporary name, then rename). An entry that cannot be read, parsed or checked is
ignored (the fits are computed again and the entry replaced); a cache that cannot be
written is skipped silently: the cache only ever saves time.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.files import file_sha256, json_sha256, save_text_atomic
from cutctl.forces.hmm import HmmFit

CACHE_FORMAT = 1  # bump when the entry's layout changes
LIBRARIES = ("numpy", "scipy", "scikit-learn", "hmmlearn")
FORCES_DIR = Path(__file__).resolve().parent


def cache_dir() -> Path | None:
    """The cache folder (None: caching is off)."""
    value = os.environ.get("CUTCTL_CACHE_DIR")
    if value is not None:
        return None if value.strip() in ("", "off") else Path(value)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cutctl"


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of the force model's code: every ``cutctl/forces/*.py`` and the libraries'
    versions."""
    digest = hashlib.sha256()
    for source in sorted(FORCES_DIR.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    for name in LIBRARIES:
        try:
            version = metadata.version(name)
        except metadata.PackageNotFoundError:
            version = "absent"
        digest.update(f"{name}={version};".encode())
    return digest.hexdigest()


def entry_key(data_path: str | os.PathLike[str], settings: dict[str, Any]) -> str:
    """The key of the reference computed from ``data_path`` with ``settings`` (JSON-able)."""
    document = {"format": CACHE_FORMAT, "data_sha256": file_sha256(data_path, "human data"),
                "settings": settings, "code_sha256": code_digest()}
    return json_sha256(document)


def _fit_to_json(fit: HmmFit) -> dict[str, Any]:
    entry = fit.to_json()
    entry["restart_log_likelihoods"] = [float(v) for v in fit.restart_log_likelihoods]
    return entry


def _fit_from_json(entry: dict[str, Any]) -> HmmFit:
    return HmmFit(v_L=float(entry["v_L"]), v_U=float(entry["v_U"]),
                  var_L=float(entry["var_L"]), var_U=float(entry["var_U"]),
                  Q=np.asarray(entry["Q"], dtype=np.float64).reshape(2, 2),
                  startprob=np.asarray(entry["startprob"], dtype=np.float64).reshape(2),
                  pi=np.asarray(entry["pi"], dtype=np.float64).reshape(2),
                  occupancy=np.asarray(entry["occupancy"], dtype=np.float64).reshape(2),
                  log_likelihood=float(entry["log_likelihood"]),
                  n_samples=int(entry["n_samples"]), n_sequences=int(entry["n_sequences"]),
                  restart=int(entry["restart"]), n_iter=int(entry["n_iter"]),
                  converged=bool(entry["converged"]),
                  restart_log_likelihoods=tuple(float(v) for v in
                                                entry["restart_log_likelihoods"]))


def load(key: str, feature_names: tuple[str, ...], n_trials: int
         ) -> tuple[dict[str, list[float]], tuple[HmmFit, ...]] | None:
    """The cached (per-trial model features, fits) under ``key``, or None.

    None when caching is off, the entry is absent, or it does not hold exactly
    ``n_trials`` values of every feature in ``feature_names`` and as many fits.
    """
    folder = cache_dir()
    if folder is None:
        return None
    try:
        document = json.loads((folder / f"human-reference-{key}.json").read_text())
        if document.get("key") != key:
            return None
        features = {name: [float(v) for v in document["features"][name]]
                    for name in feature_names}
        fits = tuple(_fit_from_json(entry) for entry in document["fits"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    if len(fits) != n_trials or any(len(v) != n_trials for v in features.values()):
        return None
    return features, fits


def store(key: str, features: dict[str, list[float]], fits: tuple[HmmFit, ...]) -> None:
    """Write the entry under ``key`` (atomically); a failure to write is ignored."""
    folder = cache_dir()
    if folder is None:
        return
    values = {name: [float(v) for v in column] for name, column in features.items()}
    if not all(math.isfinite(v) for column in values.values() for v in column):
        return  # a non-finite feature is not worth keeping (and not standard JSON)
    document = {"key": key, "format": CACHE_FORMAT, "features": values,
                "fits": [_fit_to_json(fit) for fit in fits]}
    try:
        folder.mkdir(parents=True, exist_ok=True)
        save_text_atomic(folder / f"human-reference-{key}.json", json.dumps(document))
    except OSError:
        pass
