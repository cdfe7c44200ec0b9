"""Settings of the force model F, read from ``robots/force_model.toml``.

Every value, and where it comes from, is documented in that file; this module
only parses and validates it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cutctl.errors import ConfigError
from cutctl.files import load_toml, toml_number
from cutctl.paths import ROBOTS_DIR

FORCE_MODEL_TOML = ROBOTS_DIR / "force_model.toml"


@dataclass(frozen=True)
class ForceModelSettings:
    """Parameters of the force model F (units in the field comments).

    Attributes:
        force_scale_N: Force that equals 1.0 in a normalised profile [N].
        sample_rate_hz: Rate of the analysed profiles, the reference sensor's [Hz].
        antialias_cutoff_hz: Cutoff of the zero-phase Butterworth low-pass [Hz].
        antialias_order: Order of that Butterworth filter.
        min_cut_s: Shortest in-tissue run that counts as a cut [s].
        analysis_samples: Samples analysed per cut (the first ones).
        E: Normalised Maxwell stiffness.
        eta: Normalised Maxwell viscosity [s] (time constant eta / E).
        n_restarts: EM initialisations of the HMM; the best likelihood is kept.
        n_iter: Largest number of EM iterations per restart.
        tol: EM stops when the log-likelihood gains less than this.
        min_covar: Floor on the regime variances [(normalised force / s)^2]
            (the fitted variances are clamped to it after EM, :mod:`cutctl.forces.hmm`).
        min_fit_samples: Fewest virtual-velocity samples to fit the HMM.
    """

    force_scale_N: float = 10.0  # [N]
    sample_rate_hz: float = 30.0  # [Hz]
    antialias_cutoff_hz: float = 12.0  # [Hz]
    antialias_order: int = 8
    min_cut_s: float = 0.5  # [s]
    analysis_samples: int = 120
    E: float = 1.0
    eta: float = 0.5  # [s] with E = 1
    n_restarts: int = 10
    n_iter: int = 100
    tol: float = 0.01
    min_covar: float = 1e-6
    min_fit_samples: int = 30

    @property
    def dt(self) -> float:
        """Sampling period of the analysed profiles [s]: 1/30 s by default (DESIGN.md).

        The human data file records dt = 0.0333 s (a rounding of 1/30 s); the
        features of the 18 human trials differ by up to 0.7 % (Energy) between
        the two, see ``robots/force_model.toml``.
        """
        return 1.0 / self.sample_rate_hz

    def replace(self, **changes: Any) -> ForceModelSettings:
        """A copy with some fields changed (validated like a loaded file)."""
        new = dataclasses.replace(self, **changes)
        _validate(new, "settings")
        return new

    def to_json(self) -> dict[str, float | int]:
        """Plain dict of every field (for provenance in output files)."""
        return dataclasses.asdict(self)


# (TOML table, key, field, kind) for every setting.
_SCHEMA: tuple[tuple[str, str, str, type], ...] = (
    ("signal", "force_scale_N", "force_scale_N", float),
    ("signal", "sample_rate_hz", "sample_rate_hz", float),
    ("signal", "antialias_cutoff_hz", "antialias_cutoff_hz", float),
    ("signal", "antialias_order", "antialias_order", int),
    ("signal", "min_cut_s", "min_cut_s", float),
    ("signal", "analysis_samples", "analysis_samples", int),
    ("maxwell", "E", "E", float),
    ("maxwell", "eta", "eta", float),
    ("hmm", "n_restarts", "n_restarts", int),
    ("hmm", "n_iter", "n_iter", int),
    ("hmm", "tol", "tol", float),
    ("hmm", "min_covar", "min_covar", float),
    ("hmm", "min_fit_samples", "min_fit_samples", int),
)


def load_settings(path: str | Path | None = None) -> ForceModelSettings:
    """Read and validate the force-model settings.

    Args:
        path: TOML file; ``robots/force_model.toml`` when None.

    Returns:
        The settings.

    Raises:
        ConfigError: The file is missing, not TOML, lacks a key or has a bad value.
    """
    source = Path(path) if path is not None else FORCE_MODEL_TOML
    table = load_toml(source, "config")
    values: dict[str, Any] = {}
    for section, key, field, kind in _SCHEMA:
        node = table.get(section)
        if not isinstance(node, dict) or key not in node:
            raise ConfigError(f"config {source}: missing key '{section}.{key}'")
        value = node[key]
        number = toml_number(value, integer=kind is int)
        if number is None:
            noun = "an integer" if kind is int else "a number"
            raise ConfigError(f"config {source}: key '{section}.{key}' must be {noun}, "
                              f"got {value!r}")
        values[field] = kind(number)
    settings = ForceModelSettings(**values)
    _validate(settings, f"config {source}")
    return settings


@functools.lru_cache(maxsize=1)
def default_settings() -> ForceModelSettings:
    """The settings of ``robots/force_model.toml`` (read once per process)."""
    return load_settings()


def _validate(s: ForceModelSettings, where: str) -> None:
    """Raise ConfigError naming the first invalid field of ``s``."""
    positive = ("force_scale_N", "sample_rate_hz", "antialias_cutoff_hz", "E", "eta",
                "tol", "min_covar")
    for name in positive:
        value = getattr(s, name)
        if not math.isfinite(value) or value <= 0.0:
            raise ConfigError(f"{where}: '{name}' must be a positive number, got {value!r}")
    if not math.isfinite(s.min_cut_s) or s.min_cut_s < 0.0:
        raise ConfigError(f"{where}: 'min_cut_s' must be >= 0, got {s.min_cut_s!r}")
    for name, low in (("antialias_order", 1), ("analysis_samples", 2), ("n_restarts", 1),
                      ("n_iter", 1), ("min_fit_samples", 7)):
        value = getattr(s, name)
        if value < low:
            raise ConfigError(f"{where}: '{name}' must be an integer >= {low}, got {value!r}")
    if s.antialias_cutoff_hz >= 0.5 * s.sample_rate_hz:
        raise ConfigError(f"{where}: 'antialias_cutoff_hz' ({s.antialias_cutoff_hz} Hz) must "
                          f"be below the Nyquist frequency {0.5 * s.sample_rate_hz} Hz of "
                          "'sample_rate_hz'")
    # Forward-Euler Maxwell integration is stable only for dt * E / eta < 2.
    if s.dt * s.E / s.eta >= 2.0:
        raise ConfigError(f"{where}: dt * E / eta = {s.dt * s.E / s.eta:.3g} must be < 2 "
                          "(forward-Euler Maxwell integration would be unstable)")
