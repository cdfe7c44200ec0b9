#!/usr/bin/env python3
"""The lab phantom against the human force profiles as a whole (issue 20).

Runs the real chain (generate(rho, seed) -> execute in simulation -> features) over
rho x seeds in a process pool, keeps for every trial its features and its force-profile
statistics (:mod:`cutctl.optimise.profile_targets`: cut means, within-cut CV, hold time
near the peak, HMM pi_U, levels and dwell, the largest force, in newtons too), and prints

* the targets, computed from the 18 human trials only, beside the robot's figures;
* coverage, the main objective: each human trial's nearest robot trial over rho and
  seeds in z over Amplitude, Consistency, Smoothness, Energy (the table: human, nearest
  rho and seed, distance), its median and largest distance;
* each human's best rho (the rho whose seeds' median distance to it is least) and that
  distance, and the surgeons' best rho against the trainees' (held-out validation);
* the outcome checks of issue 20: Energy's largest per-rho mean against the humans'
  median, the largest force against 1.2 x the humans' largest (force_scale_N), Pearson
  r(rho, f) with p for Smoothness, Consistency, Confidence and Energy (seeds as
  independent trials), every rho's feature means against the human range.

``--from FILE`` re-reads a previous run's JSON instead of running trials.

Usage: nice -n 15 python tools/phantom_profiles.py [--tissue-config FILE]
       [--rho 1:10:10] [--seeds 0:3] [--workers 2] [--realism lab] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cutctl.forces.feature_names import FEATURE_NAMES, MODEL_FEATURES
from cutctl.optimise.profile_targets import (
    ProfileStats,
    coverage,
    feature_matrix,
    human_profile_stats,
    population_targets,
)


def _prepare(tissue_config: str | None, realism: str) -> None:
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass
    from cutctl.optimise.trial import TrialSettings, prepare_worker

    prepare_worker(TrialSettings(realism=realism))


def one_trial(rho: float, seed: int, tissue_config: str | None, realism: str) -> dict[str, Any]:
    """One trial of the chain with its profile statistics (a top-level function: picklable)."""
    from cutctl.errors import ExecutionRefused, NotEnoughDataError, SolverError
    from cutctl.execute.pipeline import ExecuteOptions, execute_trajectory
    from cutctl.forces.features import features_from_log
    from cutctl.forces.settings import default_settings
    from cutctl.optimise.profile_targets import profile_stats
    from cutctl.optimise.trial import _scene
    from cutctl.skill.generate import generate_trajectory

    start = time.perf_counter()
    record: dict[str, Any] = {"rho": rho, "seed": seed}
    try:
        trajectory = generate_trajectory(rho, seed=seed)
        options = ExecuteOptions(realism=realism, noise_seed=seed, tissue_config=tissue_config)
        panda, scene = _scene(None)
        execution = execute_trajectory(trajectory, options, panda=panda, scene=scene)
        if not execution.ok:
            record["error"] = str(execution.report.get("error") or "execution failed")
            return record
        log = execution.log
        result = features_from_log(log, seed=seed)
    except (ExecutionRefused, NotEnoughDataError, SolverError) as exc:
        record["error"] = str(exc).splitlines()[0]
        return record
    settings = default_settings()
    stats = profile_stats(result.profiles, result.hmm, settings.eta, settings.dt)
    inside = np.asarray(log["in_tissue"], dtype=bool)
    cutting = -np.asarray(log["force"], dtype=float)[:, 0]
    record.update(raw=dict(result.raw), z=dict(result.z), stats=stats.to_json(),
                  peak_log_N=float(cutting[inside].max()) if inside.any() else 0.0,
                  peak_profile_N=stats.peak * settings.force_scale_N,
                  wall_s=time.perf_counter() - start)
    return record


def run(rhos: list[float], seeds: list[int], tissue_config: str | None, realism: str,
        workers: int) -> list[dict[str, Any]]:
    jobs = [(rho, seed) for rho in rhos for seed in seeds]
    records = []
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_prepare,
                             initargs=(tissue_config, realism)) as pool:
        futures = [pool.submit(one_trial, rho, seed, tissue_config, realism)
                   for rho, seed in jobs]
        for future in as_completed(futures):
            records.append(future.result())
    return sorted(records, key=lambda r: (r["rho"], r["seed"]))


def _grid(text: str) -> list[float]:
    start, stop, count = text.split(":")
    return [float(v) for v in np.linspace(float(start), float(stop), int(count))]


def _pearson(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    from scipy.stats import pearsonr

    result = pearsonr(x, y)
    return float(result.statistic), float(result.pvalue)


def analyse(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Targets, coverage, best rho per human and the outcome checks (printed and returned)."""
    from cutctl.forces.reference import human_reference
    from cutctl.forces.settings import default_settings

    reference = human_reference()
    scale = default_settings().force_scale_N
    ok = [r for r in records if "error" not in r]
    failed = [r for r in records if "error" in r]
    human_stats = human_profile_stats()
    human_targets = population_targets(human_stats, reference.features)
    robot_stats = [ProfileStats.from_json(r["stats"]) for r in ok]
    robot_raw = {name: np.array([r["raw"][name] for r in ok]) for name in FEATURE_NAMES}
    robot_targets = population_targets(robot_stats, robot_raw)
    print(f"trials: {len(ok)} ok, {len(failed)} failed"
          + "".join(f"\n  failed rho {r['rho']:g} seed {r['seed']}: {r['error']}"
                    for r in failed))
    print("\ntarget (18 humans)           human                  robot")
    for key in ("between_cv", "between_share", "peak_max"):
        print(f"  {key:26s} {human_targets[key]:8.3f}               {robot_targets[key]:8.3f}")
    for key in ("within_cv", "hold_s", "pi_u", "level_l", "level_u", "dwell_u_s", "peak"):
        h, r = human_targets[key], robot_targets[key]
        print(f"  {key:26s} {h[0]:6.3f} [{h[1]:.3f}, {h[2]:.3f}]   {r[0]:6.3f} "
              f"[{r[1]:.3f}, {r[2]:.3f}]")
    print("  feature correlation (A-C, A-S, A-E, C-S, C-E, S-E):")
    pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    hc, rc = human_targets["feature_correlation"], robot_targets["feature_correlation"]
    print("    human " + " ".join(f"{hc[i][j]:+.2f}" for i, j in pairs))
    print("    robot " + " ".join(f"{rc[i][j]:+.2f}" for i, j in pairs))

    human_z = feature_matrix(reference.z)
    robot_z = feature_matrix({name: [r["z"][name] for r in ok] for name in MODEL_FEATURES})
    cover = coverage(human_z, robot_z)
    subjects = [str(s) for s in reference.subjects]
    rhos = sorted({r["rho"] for r in ok})
    rho_of = np.array([r["rho"] for r in ok])
    distances = np.sqrt(((human_z[:, None, :] - robot_z[None, :, :]) ** 2).sum(-1))  # (18, N)
    per_rho = np.array([[float(np.median(distances[h, rho_of == rho])) for rho in rhos]
                        for h in range(len(subjects))])  # (18, rhos)
    best = np.argmin(per_rho, axis=1)
    print("\ncoverage: human  nearest(rho, seed)  distance   best rho  median distance")
    table = []
    for h, subject in enumerate(subjects):
        near = ok[int(cover.nearest[h])]
        row = {"subject": subject, "surgeon": bool(reference.is_surgeon[h]),
               "nearest_rho": near["rho"], "nearest_seed": near["seed"],
               "distance": float(cover.distance[h]), "best_rho": rhos[int(best[h])],
               "best_rho_distance": float(per_rho[h, best[h]])}
        table.append(row)
        print(f"  {subject:3s}{'*' if row['surgeon'] else ' '}   rho {near['rho']:5.2f} seed "
              f"{near['seed']:3d}   {row['distance']:6.2f}     {row['best_rho']:5.2f}     "
              f"{row['best_rho_distance']:6.2f}")
    surgeon = np.asarray(reference.is_surgeon, dtype=bool)
    best_rho = np.array([row["best_rho"] for row in table])
    print(f"  median {cover.median:.2f}, largest {cover.worst:.2f} (targets <= 1.0, <= 1.5); "
          f"best rho: surgeons {best_rho[surgeon].mean():.2f}, trainees "
          f"{best_rho[~surgeon].mean():.2f} (mean)")

    energy_means = {rho: float(np.mean(robot_raw["Energy"][rho_of == rho])) for rho in rhos}
    human_energy_median = float(np.median(reference.features["Energy"]))
    peak = max(r["peak_log_N"] for r in ok)
    peak_profile = max(r["peak_profile_N"] for r in ok)
    print(f"\nEnergy: largest per-rho mean {max(energy_means.values()):.3f}, largest trial "
          f"{robot_raw['Energy'].max():.3f} (human median {human_energy_median:.3f})")
    print(f"largest force: {peak:.2f} N in the log, {peak_profile:.2f} N in the 30 Hz profiles "
          f"(limit 1.2 x {scale:g} N = {1.2 * scale:g} N)")
    correlations = {}
    for name in ("Smoothness", "Consistency", "Confidence", "Energy", "Amplitude"):
        r_value, p_value = _pearson(rho_of, robot_raw[name])
        correlations[name] = (r_value, p_value)
        print(f"  r(rho, {name:11s}) = {r_value:+.3f}  p = {p_value:.2g}")
    inside = {}
    for name in FEATURE_NAMES:
        lo, hi = float(np.min(reference.features[name])), float(np.max(reference.features[name]))
        means = [float(np.mean(robot_raw[name][rho_of == rho])) for rho in rhos]
        inside[name] = all(lo <= m <= hi for m in means)
        print(f"  {name:11s} per-rho means {min(means):+.3f}..{max(means):+.3f}  human "
              f"{lo:+.3f}..{hi:+.3f}  {'inside' if inside[name] else 'OUTSIDE'}")
    return {"human_targets": human_targets, "robot_targets": robot_targets,
            "coverage": table, "coverage_median": cover.median, "coverage_max": cover.worst,
            "energy_per_rho": energy_means, "peak_log_N": peak, "peak_profile_N": peak_profile,
            "correlations": correlations, "means_inside": inside,
            "failed": len(failed)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tissue-config", default=None)
    parser.add_argument("--rho", default="1:10:10", help="START:STOP:COUNT")
    parser.add_argument("--seeds", default="0:3", help="FIRST:COUNT")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--realism", default="lab", choices=("lab", "ideal"))
    parser.add_argument("--out", default=None, help="JSON file of the trials and the analysis")
    parser.add_argument("--from", dest="source", default=None, help="re-analyse a previous run")
    args = parser.parse_args(argv)
    if args.source:
        records = json.loads(Path(args.source).read_text())["trials"]
    else:
        first, count = (int(v) for v in args.seeds.split(":"))
        start = time.perf_counter()
        records = run(_grid(args.rho), list(range(first, first + count)), args.tissue_config,
                      args.realism, args.workers)
        wall = time.perf_counter() - start
        print(f"{len(records)} trials in {wall:.0f} s ({len(records) / wall:.2f} trials/s)")
    summary = analyse(records)
    if args.out:
        from cutctl.files import atomic_path

        with atomic_path(Path(args.out)) as tmp:
            Path(tmp).write_text(json.dumps({"tissue_config": args.tissue_config,
                                             "trials": records, "summary": summary},
                                            default=lambda o: None if isinstance(o, float)
                                            and not math.isfinite(o) else o))
    return 0


if __name__ == "__main__":
    sys.exit(main())
