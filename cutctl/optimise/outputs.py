"""Result files of ``cutctl bo`` and ``cutctl sweep`` (all written atomically).

BO, in DIR: ``bo_result.json`` (settings, objective, every evaluation, the best
observed one with the posterior at its rho, and the recommended rho: the
posterior-mean maximiser with its posterior mean and sd), ``bo_posterior.png``
(both marked) and, for expert objectives, ``bo_expert_contour.png``.

Sweep, in DIR: ``sweep.csv`` (one row per trial), ``correlations.json`` (Pearson
r, p of rho against each feature, with the paper's values) and
``sweep_features.png``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cutctl.files import save_json_atomic, save_text_atomic
from cutctl.optimise.bo import BOResult, BOSettings
from cutctl.optimise.journal import JournalRecord
from cutctl.optimise.objectives import ExpertObjective, Objective, ReferenceLike
from cutctl.optimise.sweep import (
    CORRELATIONS_NAME,
    CSV_NAME,
    FIGURE_NAME,
    SIGNIFICANCE,
    correlations,
    sweep_csv_text,
)
from cutctl.plotting import figure_name

BO_RESULT_NAME = "bo_result.json"
BO_POSTERIOR_NAME = "bo_posterior.png"
BO_CONTOUR_NAME = "bo_expert_contour.png"


def bo_result_json(result: BOResult, settings: BOSettings,
                   objective: Mapping[str, Any], extra: Mapping[str, Any] | None = None,
                   ) -> dict[str, Any]:
    """The content of bo_result.json.

    ``best`` is the best observed evaluation (its journal record) with
    ``posterior_mean`` / ``posterior_std`` of the GP at its rho; ``recommended``
    is ``{"rho", "posterior_mean", "posterior_std", "method"}``, the maximiser of
    the posterior mean. Both are null when every evaluation failed / there is none.
    """
    best: dict[str, Any] | None = None
    if result.best is not None:
        best = result.best.to_json()
        if result.best_posterior is not None:
            best["posterior_mean"] = result.best_posterior.mean
            best["posterior_std"] = result.best_posterior.std
    recommended: dict[str, Any] | None = None
    if result.recommended is not None:
        recommended = {**result.recommended.to_json(),
                       "method": "argmax of the GP posterior mean over "
                                 f"[{settings.rho_min:g}, {settings.rho_max:g}]"}
    return {
        "objective": dict(objective),
        "settings": {"iterations": settings.iterations, **settings.header_config()},
        **dict(extra or {}),
        "n_evaluations": len(result.records),
        "n_failed": sum(not r.ok for r in result.records),
        "best": best,
        "recommended": recommended,
        "evaluations": [r.to_json() for r in result.records],
    }


def write_bo_outputs(out_dir: str | Path, result: BOResult, settings: BOSettings,
                     objective: Objective, extra: Mapping[str, Any] | None = None,
                     plot: bool = True, figure_format: str = "png") -> list[Path]:
    """Write bo_result.json and the figures (in ``figure_format``: png, pdf or svg);
    returns the paths written."""
    from cutctl.optimise.plots import plot_expert_contour, plot_posterior

    out = Path(out_dir)
    posterior_path = out / figure_name(BO_POSTERIOR_NAME, figure_format)
    contour_path = out / figure_name(BO_CONTOUR_NAME, figure_format)
    written = [out / BO_RESULT_NAME]
    save_json_atomic(written[0], bo_result_json(result, settings, objective.describe(), extra))
    if plot and result.gp is not None:
        plot_posterior(result.records, result.gp, (settings.rho_min, settings.rho_max),
                       settings.epsilon, objective.spec, result.best, result.recommended,
                       posterior_path)
        written.append(posterior_path)
        if isinstance(objective, ExpertObjective):
            plot_expert_contour(objective, result.records, result.best, contour_path)
            written.append(contour_path)
    return written


def write_sweep_outputs(out_dir: str | Path, records: Sequence[JournalRecord],
                        reference: ReferenceLike | None = None, plot: bool = True,
                        figure_format: str = "png") -> tuple[dict[str, dict[str, Any]], list[Path]]:
    """Write sweep.csv, correlations.json and the figure; returns (correlations, paths)."""
    out = Path(out_dir)
    table = correlations(records)
    save_text_atomic(out / CSV_NAME, sweep_csv_text(records))
    save_json_atomic(out / CORRELATIONS_NAME, {
        "method": "Pearson r of rho against each raw feature over successful trials "
                  "(scipy.stats.pearsonr, two-sided p); z-scores have the same r",
        "significance_level": SIGNIFICANCE,
        "n_trials": len(records), "n_failed": sum(not r.ok for r in records),
        "features": table})
    written = [out / CSV_NAME, out / CORRELATIONS_NAME]
    if plot:
        from cutctl.optimise.plots import plot_sweep

        figure_path = out / figure_name(FIGURE_NAME, figure_format)
        plot_sweep(records, table, reference, figure_path)
        written.append(figure_path)
    return table, written
