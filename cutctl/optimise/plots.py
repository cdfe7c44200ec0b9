"""Figures of BO runs and sweeps (matplotlib, Agg backend, atomic PNG writes).

- :func:`plot_posterior`: GP posterior mean with its 95 % interval
  (μ ± 1.96 σ), the samples in order, the best observed sample and the
  recommended rho (posterior-mean maximiser), with the EI of the final
  posterior below (the paper's figs 4 and 5).
- :func:`plot_expert_contour`: the 1-NN expert score over the z-scored
  (Amplitude, Consistency) plane, the 15 scored human trials and the samples.
- :func:`plot_sweep`: each feature against rho, with the human surgeons' values
  and the trainees' mean and range as reference lines.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.optimise.acquisition import expected_improvement
from cutctl.optimise.bo import PosteriorPoint
from cutctl.optimise.gp import GaussianProcess
from cutctl.optimise.journal import JournalRecord
from cutctl.optimise.objectives import (
    EXPERT_FEATURES,
    FEATURE_NAMES,
    ExpertObjective,
    ReferenceLike,
)
from cutctl.plotting import pyplot, save_figure

Z95 = 1.959963984540054  # two-sided 95 % quantile of N(0, 1)


def plot_posterior(records: Sequence[JournalRecord], gp: GaussianProcess,
                   rho_range: tuple[float, float], epsilon: float, objective_label: str,
                   best: JournalRecord | None, recommended: PosteriorPoint | None,
                   path: str | Path) -> None:
    """GP posterior over rho with the samples, the best observed one and the
    recommended rho; EI below."""
    plt = pyplot()
    grid = np.linspace(rho_range[0], rho_range[1], 901)
    post = gp.predict(grid)
    mean_n, std_n = gp.predict_normalised(grid)
    ei = expected_improvement(mean_n, std_n, gp.normalise(gp.y_best), epsilon)
    fig, (ax, ax_ei) = plt.subplots(2, 1, figsize=(7.0, 5.5), sharex=True,
                                    gridspec_kw={"height_ratios": [3, 1]})
    ax.fill_between(grid, post.mean - Z95 * post.std, post.mean + Z95 * post.std,
                    color="tab:blue", alpha=0.2, label="95 % interval")
    ax.plot(grid, post.mean, color="tab:blue", label="posterior mean")
    ok = [r for r in records if r.ok and r.value is not None]
    failed = [r for r in records if not r.ok]
    if ok:
        ax.scatter([r.rho for r in ok], [r.value for r in ok], color="k", zorder=3,
                   label="samples")
        for r in ok:
            ax.annotate(str(r.index + 1), (r.rho, r.value or 0.0), textcoords="offset points",
                        xytext=(4, 4), fontsize=8)
    if failed:
        y_fail = np.interp([r.rho for r in failed], grid, post.mean)
        ax.scatter([r.rho for r in failed], y_fail, marker="x", color="tab:red", zorder=3,
                   label="failed trials")
    if best is not None and best.value is not None:
        ax.scatter([best.rho], [best.value], marker="*", s=220, color="gold",
                   edgecolors="k", zorder=4,
                   label=f"best observed: rho = {best.rho:.2f} (#{best.index + 1})")
        ax.axvline(best.rho, color="goldenrod", linestyle=":", linewidth=1.0)
    if recommended is not None:
        ax.errorbar([recommended.rho], [recommended.mean], yerr=[Z95 * recommended.std],
                    fmt="D", color="tab:green", markeredgecolor="k", capsize=4, zorder=5,
                    label=f"recommended: rho = {recommended.rho:.2f} (max of the mean)")
        ax.axvline(recommended.rho, color="tab:green", linestyle="--", linewidth=1.0)
    ax.set_ylabel(objective_label)
    ax.set_title(f"Bayesian optimisation of rho: {objective_label}")
    ax.legend(fontsize=8, loc="best")
    ax_ei.plot(grid, ei, color="tab:orange")
    ax_ei.set_ylabel(f"EI (ξ = {epsilon:g})")
    ax_ei.set_xlabel("rho")
    margin = 0.02 * (rho_range[1] - rho_range[0])  # markers at the ends stay visible
    ax_ei.set_xlim(rho_range[0] - margin, rho_range[1] + margin)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def plot_expert_contour(objective: ExpertObjective, records: Sequence[JournalRecord],
                        chosen: JournalRecord | None, path: str | Path) -> None:
    """Expert score (1-NN) over the z-scored (Amplitude, Consistency) plane."""
    plt = pyplot()
    samples = [r for r in records if r.ok and all(f in r.z for f in EXPERT_FEATURES)]
    xs = [objective.points[:, 0], np.array([r.z[EXPERT_FEATURES[0]] for r in samples])]
    ys = [objective.points[:, 1], np.array([r.z[EXPERT_FEATURES[1]] for r in samples])]
    x_all, y_all = np.concatenate(xs), np.concatenate(ys)
    pad = 0.5
    ax_grid = np.linspace(np.min(x_all) - pad, np.max(x_all) + pad, 300)
    ay_grid = np.linspace(np.min(y_all) - pad, np.max(y_all) + pad, 300)
    gx, gy = np.meshgrid(ax_grid, ay_grid)
    score = objective.predict(gx, gy)
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    levels = np.arange(-0.5, 3.6, 1.0)
    mesh = ax.contourf(gx, gy, score, levels=levels, cmap="viridis", alpha=0.6)
    cbar = fig.colorbar(mesh, ax=ax, ticks=[0, 1, 2, 3])
    cbar.set_label(f"expert {objective.expert} score (1-NN)")
    ax.scatter(objective.points[:, 0], objective.points[:, 1], c="white", edgecolors="k",
               s=40, label="human trials (scored)", zorder=3)
    for (px, py), subject in zip(objective.points, objective.subjects, strict=True):
        ax.annotate(subject, (px, py), textcoords="offset points", xytext=(4, 3), fontsize=7)
    if samples:
        ax.plot(xs[1], ys[1], color="tab:red", linewidth=0.8, alpha=0.6)
        ax.scatter(xs[1], ys[1], marker="s", color="tab:red", s=30, label="BO samples",
                   zorder=4)
        for r, px, py in zip(samples, xs[1], ys[1], strict=True):
            ax.annotate(str(r.index + 1), (px, py), textcoords="offset points",
                        xytext=(4, -9), fontsize=8, color="tab:red")
    if chosen is not None and all(f in chosen.z for f in EXPERT_FEATURES):
        ax.scatter([chosen.z[EXPERT_FEATURES[0]]], [chosen.z[EXPERT_FEATURES[1]]], marker="*",
                   s=200, color="gold", edgecolors="k", zorder=5,
                   label=f"chosen (rho = {chosen.rho:.2f})")
    ax.set_xlabel("z(Amplitude)")
    ax.set_ylabel("z(Consistency)")
    ax.set_title(f"Expert {objective.expert}: score over force features")
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def plot_sweep(rows: Sequence[JournalRecord], correlations: Mapping[str, Mapping[str, Any]],
               reference: ReferenceLike | None, path: str | Path) -> None:
    """Scatter of each raw feature against rho, with human reference lines."""
    plt = pyplot()
    ok = [r for r in rows if r.ok]
    fig, grid = plt.subplots(2, 3, figsize=(13.0, 7.5))
    axes = list(grid.ravel())
    legend_ax = axes.pop()
    for ax, name in zip(axes, FEATURE_NAMES, strict=True):
        rho = np.array([r.rho for r in ok if name in r.raw])
        value = np.array([r.raw[name] for r in ok if name in r.raw])
        ax.scatter(rho, value, s=14, color="k", alpha=0.7, label="robot trials")
        if reference is not None and name in reference.features:
            _reference_lines(ax, reference, name)
        stats = correlations.get(name, {})
        r_value, p_value = stats.get("r"), stats.get("p")
        title = name if r_value is None else f"{name}: r = {r_value:.2f}, p = {p_value:.2g}"
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("rho")
        ax.set_ylabel(f"{name} (raw)")
    handles, labels = axes[0].get_legend_handles_labels()
    legend_ax.axis("off")
    legend_ax.legend(handles, labels, loc="center", fontsize=10)
    fig.suptitle(f"Features against rho ({len(ok)} successful trials)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _reference_lines(ax: Any, reference: ReferenceLike, name: str) -> None:
    values = np.asarray(reference.features[name], dtype=np.float64)
    surgeon = np.asarray(reference.is_surgeon, dtype=bool)
    subjects = [str(s) for s in np.asarray(reference.subjects)]
    trainees = values[~surgeon]
    trainees = trainees[np.isfinite(trainees)]
    if trainees.size:
        ax.axhspan(float(np.min(trainees)), float(np.max(trainees)), color="tab:orange",
                   alpha=0.12, label="trainees' range")
        ax.axhline(float(np.mean(trainees)), color="tab:orange", linestyle="--",
                   label="trainees' mean")
    for index in np.flatnonzero(surgeon):
        if np.isfinite(values[index]):
            ax.axhline(float(values[index]), color="tab:green", linewidth=1.2,
                       label="surgeons" if index == np.flatnonzero(surgeon)[0] else None)
            ax.annotate(subjects[index], (1.0, float(values[index])),
                        xycoords=("axes fraction", "data"), fontsize=7, color="tab:green",
                        ha="right", va="bottom")
