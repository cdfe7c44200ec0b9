"""Figures of the force model: regimes over a force profile, features among the humans.

Regime figure: per cut, the normalised 30 Hz force with the Viterbi regime of
every sampling interval shaded (the velocity sample v[n] drives f[n] -> f[n+1],
so it colours [t_n, t_n+1)), and the lower / upper force envelopes: the force
the Maxwell element would produce if driven at the regime's mean virtual
velocity v_k from the profile's first sample,

    f_k[n] = eta v_k + (f[0] - eta v_k) (1 - E dt / eta)^n,

which relaxes (time constant eta / E = 0.5 s) to the regime's force level
eta v_k (dotted). Below it, the virtual velocity with each regime's mean
+- one standard deviation.

Feature figure: Consistency vs Smoothness and Amplitude vs Energy of the 18
human trials (trainees: circles, surgeons: stars, each labelled), with the
robot's excision as a red cross when given.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cutctl.forces.features import FeatureResult
from cutctl.forces.hmm import HmmParams, decode
from cutctl.forces.maxwell import step_response, virtual_velocity
from cutctl.forces.reference import HumanReference
from cutctl.forces.settings import ForceModelSettings
from cutctl.plotting import pyplot, save_figure

FloatArray = NDArray[np.float64]

REGIME_COLOURS = ("tab:blue", "tab:red")  # L, U
REGIME_NAMES = ("L", "U")


def _runs(states: NDArray[np.int64]) -> list[tuple[int, int, int]]:
    """(first index, last index, state) of each run of equal states."""
    if states.size == 0:
        return []
    change = np.flatnonzero(np.diff(states)) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change - 1, [states.size - 1]))
    return [(int(a), int(b), int(states[a])) for a, b in zip(starts, ends, strict=True)]


def _draw_cut(ax_force: Any, ax_velocity: Any | None, profile: FloatArray, params: HmmParams,
              settings: ForceModelSettings, title: str) -> None:
    """Force with shaded regimes and envelopes (and velocity with regime bands)."""
    dt, E, eta = settings.dt, settings.E, settings.eta
    t = np.arange(profile.size) * dt
    velocity = virtual_velocity(profile, dt, E, eta)
    states = decode(params, [velocity])[0]
    for first, last, state in _runs(states):  # shade [t_first, t_last+1) per regime run
        for ax in (ax_force, ax_velocity):
            if ax is not None:
                ax.axvspan(t[first], t[last + 1], color=REGIME_COLOURS[state], alpha=0.12, lw=0)
    for k, v in enumerate(params.means):
        envelope = step_response(float(v), profile.size, dt, E, eta, f0=float(profile[0]))
        ax_force.plot(t, envelope, ls="--", lw=1.5, color=REGIME_COLOURS[k],
                      label=f"envelope {REGIME_NAMES[k]} (-> {eta * v:.2f})")
        ax_force.axhline(eta * v, ls=":", lw=1.0, color=REGIME_COLOURS[k])
    ax_force.plot(t, profile, color="k", lw=1.6, label="force")
    ax_force.set_title(title, fontsize=9)
    ax_force.set_ylabel("force / force scale")
    if ax_velocity is not None:
        tv = t[:-1] + 0.5 * dt
        for k, (v, var) in enumerate(zip(params.means, params.variances, strict=True)):
            sd = float(np.sqrt(var))
            ax_velocity.axhspan(v - sd, v + sd, color=REGIME_COLOURS[k], alpha=0.2, lw=0)
            ax_velocity.axhline(v, color=REGIME_COLOURS[k], lw=1.0, ls="--",
                                label=f"v_{REGIME_NAMES[k]} = {v:.2f}")
        ax_velocity.plot(tv, velocity, color="k", lw=1.0)
        ax_velocity.set_ylabel("virtual velocity [1/s]")
        ax_velocity.set_xlabel("time in cut [s]")
    else:
        ax_force.set_xlabel("time in cut [s]")


def plot_regimes(profiles: Sequence[FloatArray], params: HmmParams,
                 settings: ForceModelSettings, path: str | Path, title: str = "",
                 max_cuts: int = 6) -> Path:
    """Force profiles with HMM regimes and envelopes, one column per cut.

    Args:
        profiles: Normalised 30 Hz profiles (windowed), one per cut.
        params: Sorted HMM fitted to them.
        settings: Force-model settings (dt, E, eta).
        path: PNG file to write (atomically).
        title: Figure title.
        max_cuts: Draw at most this many cuts.

    Returns:
        The path written.
    """
    plt = pyplot()
    shown = [np.asarray(p) for p in profiles[:max_cuts] if len(p) >= 2]
    n = max(len(shown), 1)
    fig, axes = plt.subplots(2, n, figsize=(4.2 * n, 5.6), squeeze=False, sharey="row",
                             gridspec_kw={"height_ratios": [3, 2]})
    try:
        for i, profile in enumerate(shown):
            _draw_cut(axes[0, i], axes[1, i], profile, params, settings, f"cut {i + 1}")
        axes[0, 0].legend(fontsize=7, loc="best")
        axes[1, 0].legend(fontsize=7, loc="best")
        fig.suptitle(title or "force profile and HMM regimes (shaded: Viterbi L / U)")
        fig.tight_layout()
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)


def plot_human_regimes(reference: HumanReference, profiles: Sequence[Sequence[FloatArray]],
                       settings: ForceModelSettings, path: str | Path) -> Path:
    """First cut of each human trial with its trial's regimes and envelopes.

    Args:
        reference: The human reference (fits and subjects).
        profiles: Per trial, its cut profiles.
        settings: Force-model settings.
        path: PNG file to write.

    Returns:
        The path written.
    """
    plt = pyplot()
    n = len(reference.fits)
    cols = 6
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 2.4 * rows), squeeze=False,
                             sharey=True)
    try:
        for i in range(rows * cols):
            ax = axes[i // cols, i % cols]
            if i >= n:
                ax.set_visible(False)
                continue
            cut = np.asarray(profiles[i][0])[: settings.analysis_samples]
            who = "surgeon" if reference.is_surgeon[i] else "trainee"
            _draw_cut(ax, None, cut, reference.fits[i], settings,
                      f"{reference.subjects[i]} ({who}), cut 1")
            ax.set_ylabel("")
            ax.set_xlabel("")
        fig.suptitle("human trials: first cut, trial HMM regimes (blue L, red U) and envelopes")
        fig.tight_layout()
        save_figure(fig, path, dpi=100)
    finally:
        plt.close(fig)
    return Path(path)


def plot_features_among_humans(reference: HumanReference, path: str | Path,
                               robot: FeatureResult | None = None,
                               robot_label: str = "robot") -> Path:
    """Consistency vs Smoothness and Amplitude vs Energy: humans and (optionally) the robot.

    Args:
        reference: The human reference set.
        path: PNG file to write.
        robot: The robot's features, drawn as a red cross.
        robot_label: Its label.

    Returns:
        The path written.
    """
    plt = pyplot()
    pairs = (("Smoothness", "Consistency"), ("Energy", "Amplitude"))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    try:
        for ax, (x_name, y_name) in zip(axes, pairs, strict=True):
            x, y = reference.features[x_name], reference.features[y_name]
            surgeon = reference.is_surgeon
            ax.scatter(x[~surgeon], y[~surgeon], marker="o", s=36, color="tab:gray",
                       label="trainees")
            ax.scatter(x[surgeon], y[surgeon], marker="*", s=160, color="tab:green",
                       label="surgeons")
            for xi, yi, name in zip(x, y, reference.subjects, strict=True):
                ax.annotate(str(name), (xi, yi), textcoords="offset points", xytext=(4, 3),
                            fontsize=7)
            if robot is not None:
                ax.scatter([robot.raw[x_name]], [robot.raw[y_name]], marker="X", s=140,
                           color="tab:red", label=robot_label, zorder=5)
            ax.set_xlabel(x_name)
            ax.set_ylabel(y_name)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle("force features: human reference trials"
                     + (f" and {robot_label}" if robot is not None else ""))
        fig.tight_layout()
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)
