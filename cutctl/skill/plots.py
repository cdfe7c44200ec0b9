"""Figures of model T against the demonstrations (``cutctl plot-behaviour``).

* ``behaviour_coupling.png`` — analogue of the paper's figure 2: for one
  demonstration, the measured behaviour parts x_b, y_b and pitch_b (after the
  0.6 Hz split) against the model's c_x z_b, s_y c_y z_b and c_β z_b on the
  in-tissue strokes, with the fitted sections shaded (z_b itself on top).
* ``behaviour_generated.png`` — analogue of figure 3: the blade height z over
  time for behaviours ρ = 1, 5.5 and 10, several generated samples (seeds
  0, 1, ...) over all demonstrations (grey) and the demonstration whose label
  is closest to ρ (black).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from cutctl.errors import InputError
from cutctl.plotting import figure_name, pyplot, save_figure
from cutctl.skill.generate import generate_trajectory
from cutctl.skill.learn import (
    DemoAnalysis,
    LearnSettings,
    analyse_demonstration,
    list_demonstrations,
    residualise,
)
from cutctl.skill.model import BehaviourModel
from cutctl.skill.sections import Section, stroke_sections
from cutctl.trajectory import Trajectory, load_trajectory

FIGURE_RHOS = (1.0, 5.5, 10.0)
COUPLING_FIGURE = "behaviour_coupling.png"
GENERATED_FIGURE = "behaviour_generated.png"


def _load_demos(directory: str | os.PathLike[str]) -> list[tuple[Path, Trajectory]]:
    return [(p, load_trajectory(p, require_label=True)) for p in list_demonstrations(directory)]


def _detrended_on_strokes(values: np.ndarray, t: np.ndarray, strokes: list[Section],
                          degree: int, tau: float) -> np.ndarray:
    """values on the strokes minus the per-stroke nuisance fit; NaN elsewhere."""
    out = np.full(len(t), np.nan)
    for sec in strokes:
        out[sec.slice] = residualise(values[sec.slice], t[sec.slice], degree, tau)
    return out


def plot_coupling(model: BehaviourModel, analysis: DemoAnalysis, path: str | os.PathLike[str],
                  degree: int = 2) -> None:
    """Figure 2 analogue for one analysed demonstration (see the module docstring).

    Shown on the in-tissue strokes (z_n < 0) only, each signal minus its
    per-stroke nuisance (quadratic trend and ramp-leak exponentials, as in the
    coupling fit).
    """
    plt = pyplot()
    t = analysis.t
    strokes = stroke_sections(t, analysis.nominal[:, 2])
    tau = 1.0 / (2.0 * math.pi * model.cutoff_hz)  # ramp leak [s]
    zb = analysis.behaviour[:, 2]
    c = model.coupling

    def show(values: np.ndarray) -> np.ndarray:
        return _detrended_on_strokes(values, t, strokes, degree, tau)

    rows = [
        ("z_b [mm]", show(zb) * 1e3, None),
        ("x_b [mm]", show(analysis.behaviour[:, 0]) * 1e3, show(c.c_x * zb) * 1e3),
        ("y_b [mm]", show(analysis.behaviour[:, 1]) * 1e3,
         show(analysis.y_sign * c.c_y * zb) * 1e3),
        ("pitch_b [deg]", np.degrees(show(analysis.behaviour[:, 3])),
         np.degrees(show(c.c_beta * zb))),
    ]
    fig, axes = plt.subplots(len(rows), 1, sharex=True, figsize=(10, 8))
    for ax, (name, measured, modelled) in zip(axes, rows, strict=True):
        for sec in analysis.sections:
            ax.axvspan(t[sec.start], t[sec.stop - 1], color="0.9", lw=0)
        ax.plot(t, measured, color="k", lw=0.9,
                label=f"measured (split at {model.cutoff_hz:g} Hz)")
        if modelled is not None:
            ax.plot(t, modelled, color="tab:red", lw=0.9, ls="--", label="model")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[1].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(
        f"{Path(analysis.source).name} (label {analysis.label:g}): c_x = {c.c_x:.3f}, "
        f"c_y = {c.c_y:.3f}, c_beta = {math.degrees(c.c_beta) * 1e-3:.3f} deg/mm\n"
        f"in-tissue strokes, per-stroke trend and ramp leak removed; shaded: fitted sections",
        fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def plot_generated(model: BehaviourModel, demos: list[tuple[Path, Trajectory]],
                   path: str | os.PathLike[str], samples: int = 5,
                   rhos: tuple[float, ...] = FIGURE_RHOS) -> None:
    """Figure 3 analogue: z of generated behaviours over the demonstrations."""
    plt = pyplot()
    fig, axes = plt.subplots(len(rhos), 1, sharex=True, sharey=True, figsize=(10, 8))
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, samples))
    for ax, rho in zip(np.atleast_1d(axes), rhos, strict=True):
        for _, demo in demos:
            ax.plot(demo.t, demo.position[:, 2] * 1e3, color="0.75", lw=0.6)
        closest = min(demos, key=lambda d: abs(float(d[1].label or 0.0) - rho))[1]
        ax.plot(closest.t, closest.position[:, 2] * 1e3, color="k", lw=0.9,
                label=f"demonstration, label {closest.label:g}")
        for seed in range(samples):
            traj = generate_trajectory(rho, seed=seed, model=model)
            ax.plot(traj.t, traj.position[:, 2] * 1e3, color=colours[seed], lw=0.8,
                    label="generated" if seed == 0 else None)
        ax.set_ylabel("z [mm]")
        ax.set_title(f"rho = {rho:g} ({samples} generated samples, seeds 0..{samples - 1}; "
                     f"grey: all demonstrations)", fontsize=9)
        ax.set_ylim(-6.5, 5.5)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper center", fontsize=8, ncol=2)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def plot_behaviour_figures(model: BehaviourModel, demos_dir: str | os.PathLike[str],
                           out_dir: str | os.PathLike[str], demo: str | os.PathLike[str] | None
                           = None, samples: int = 5, fmt: str = "png") -> list[Path]:
    """Write both figures into ``out_dir``; returns their paths.

    Args:
        model: Behaviour model to show.
        demos_dir: Directory of demonstrations.
        out_dir: Output directory (created if needed).
        demo: Demonstration for the coupling figure (default: the lowest label).
        samples: Generated samples per ρ in the second figure.
        fmt: File format of the figures (:data:`cutctl.plotting.FIGURE_FORMATS`).

    Raises:
        InputError: bad demonstration files or directory.
    """
    demos = _load_demos(demos_dir)
    if demo is not None:
        chosen_path = Path(demo)
        chosen = load_trajectory(chosen_path, require_label=True)
    else:
        chosen_path, chosen = min(demos, key=lambda d: float(d[1].label or 0.0))
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: not a directory")
    settings = LearnSettings(cutoff_hz=model.cutoff_hz, filter_order=model.filter_order,
                             basis=model.basis)
    analysis = analyse_demonstration(chosen, str(chosen_path), settings)
    coupling_path = out / figure_name(COUPLING_FIGURE, fmt)
    generated_path = out / figure_name(GENERATED_FIGURE, fmt)
    plot_coupling(model, analysis, coupling_path)
    plot_generated(model, demos, generated_path, samples=samples)
    return [coupling_path, generated_path]
