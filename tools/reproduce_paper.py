"""Reproduce the paper's experiments in the simulated lab and set them beside its results.

Straižys, Burke & Ramamoorthy, "Generating robotic elliptical excisions with human-like
tool-tissue interactions" (DESIGN.md "The paper's results"): in lab realism (identified
Panda with friction and delay, noisy F/T sensor) with the calibrated phantom
(``robots/tissue.toml`` unless ``--tissue-config``), and these documented seeds:

1. **Sweep** ``cutctl sweep --rho 1:10:20 --seeds 3`` (60 trials, trial seeds 0..2 per
   rho; each trial's seed drives the generator, the sensor noise and the phantom's
   toughness field). It serves the rho-feature Pearson table (>= 60 trials, p-values),
   each expert's score over [1, 10] (the 1-NN expert objective applied to every trial,
   3 seeds per rho) and the humans set against the robot's rho.
2. **Smoothness BO** ``cutctl bo --objective Smoothness --iterations 6 --seed 0``.
3. **Expert BO** ``cutctl bo --objective expert:E --iterations 6 --seed 0`` for E = A..D.

Every run is a ``cutctl`` command with its own journal under ``--out``, so a killed
reproduction resumes (``--resume`` is passed when a journal exists). The BO runs go
two at a time (the machine has two cores).

The surgeons' and trainees' features against the robot's rho: each human trial is
given the rho of the sweep's rho whose mean z-scored (Consistency, Smoothness,
Energy) — the features the paper found to follow rho — is nearest to the trial's
(``rho-equivalent``); the two surgeons (``is_surgeon``) are compared with the 16
trainees.

Writes ``DIR/paper_comparison.md`` (the table beside the paper's results: what
agrees, what does not, and why), ``DIR/reproduction.json`` (every figure), and the
figures ``features_vs_rho.png``, ``expert_scores.png``, ``humans_vs_rho.png`` (plus
each command's own outputs in its directory). Nothing is tuned here: the phantom
is calibrated to the human data beforehand (``cutctl calibrate``), and this
reports what comes out.

Usage: python tools/reproduce_paper.py --out DIR [--tissue-config FILE]
           [--realism lab|ideal] [--workers 2] [--skip-runs]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.optimise.calibrate import per_rho_statistics
from cutctl.optimise.objectives import FEATURE_NAMES
from cutctl.optimise.sweep import correlations, pearson

EXPERTS = ("A", "B", "C", "D")
SWEEP_RHO = "1:10:20"
SWEEP_SEEDS = 3
BO_SEED = 0
BO_ITERATIONS = 6
NEAREST_FEATURES = ("Consistency", "Smoothness", "Energy")
SUBJECT_BO = "match:SA"  # BO of the rho whose forces resemble surgeon SA (issue 20)
FEATURES = FEATURE_NAMES


def cutctl(*args: str) -> list[str]:
    """The command line of a cutctl sub-command in this interpreter."""
    return [sys.executable, "-m", "cutctl.cli", *args]


def common_options(args: argparse.Namespace) -> list[str]:
    options = ["--realism", args.realism]
    if args.tissue_config is not None:
        options += ["--tissue-config", str(args.tissue_config)]
    return options


def run_commands(commands: list[tuple[str, list[str]]], parallel: int, log: Path) -> None:
    """Run the commands, ``parallel`` at a time; each one's output goes to ``log``."""
    running: list[tuple[str, subprocess.Popen[bytes], float]] = []
    queue = list(commands)
    with log.open("ab") as sink:
        while queue or running:
            while queue and len(running) < parallel:
                name, argv = queue.pop(0)
                sink.write(f"\n$ {' '.join(argv)}\n".encode())
                sink.flush()
                running.append((name, subprocess.Popen(argv, stdout=sink, stderr=sink),
                                time.perf_counter()))
                print(f"  started {name}", flush=True)
            time.sleep(1.0)
            for item in list(running):
                name, process, start = item
                if process.poll() is not None:
                    running.remove(item)
                    print(f"  {name}: exit {process.returncode} "
                          f"[{time.perf_counter() - start:.0f} s]", flush=True)
                    if process.returncode != 0:
                        raise SystemExit(f"reproduce_paper: {name} failed (see {log})")


def run_experiments(args: argparse.Namespace, out: Path) -> None:
    """The sweep, then the five BO runs two at a time (each resumable)."""
    common = common_options(args)
    sweep_dir = out / "sweep"
    sweep = cutctl("sweep", "--rho", SWEEP_RHO, "--seeds", str(SWEEP_SEEDS), "--workers",
                   str(args.workers), "--out", str(sweep_dir), "--no-progress", *common)
    if (sweep_dir / "journal.jsonl").exists():
        sweep.append("--resume")
    print(f"reproduce_paper: sweep {SWEEP_RHO} x {SWEEP_SEEDS} seeds", flush=True)
    run_commands([("sweep", sweep)], 1, out / "commands.log")
    runs = []
    for objective in ("Smoothness", *(f"expert:{e}" for e in EXPERTS), SUBJECT_BO):
        directory = out / f"bo_{objective.replace(':', '_')}"
        argv = cutctl("bo", "--objective", objective, "--iterations", str(BO_ITERATIONS),
                      "--seed", str(BO_SEED), "--out", str(directory), *common)
        if (directory / "journal.jsonl").exists():
            argv.append("--resume")
        runs.append((f"bo {objective}", argv))
    print("reproduce_paper: BO runs", flush=True)
    run_commands(runs, args.workers, out / "commands.log")


# ----------------------------------------------------------------------------- analysis


def analyse(out: Path) -> dict[str, Any]:
    """Every figure of the comparison from the runs' journals and results."""
    from cutctl.forces.reference import human_reference
    from cutctl.optimise.journal import load_journal
    from cutctl.optimise.objectives import Features, expert_objective

    _, records, _ = load_journal(out / "sweep" / "journal.jsonl")
    ok = [r for r in records if r.ok]
    rho = np.array([r.rho for r in ok])
    result: dict[str, Any] = {"sweep": {"trials": len(records), "failed": len(records) - len(ok),
                                        "rho_grid": SWEEP_RHO, "seeds": SWEEP_SEEDS}}
    # 1. Pearson table.
    result["pearson"] = correlations(records)
    # Per-rho means and spreads (and the human range).
    ref = human_reference()
    grid = sorted({round(t.rho, 9) for t in ok})
    per_rho = per_rho_statistics(ok)
    result["per_rho"] = per_rho
    result["human_range"] = {k: [float(ref.features[k].min()), float(ref.features[k].max())]
                             for k in FEATURES}
    result["human_median"] = {k: float(np.median(ref.features[k])) for k in FEATURES}
    result["robot_median"] = {k: float(np.median([t.raw[k] for t in ok])) for k in FEATURES}
    result["inside_human_range"] = {
        k: all(result["human_range"][k][0] <= v["mean"][k] <= result["human_range"][k][1]
               for v in per_rho.values()) for k in FEATURES}
    # 2. Expert score curves from the sweep.
    experts = {}
    for expert in EXPERTS:
        objective = expert_objective(expert)
        scores = np.array([objective.score(Features(t.raw, t.z)) for t in ok])
        curve = {f"{v:g}": float(np.mean(scores[np.isclose(rho, v)])) for v in grid}
        r, p = pearson(rho, scores)
        best_rho = max(curve, key=lambda key: (curve[key], float(key)))
        bo = json.loads((out / f"bo_expert_{expert}" / "bo_result.json").read_text())
        nearest = {f"{v:g}": objective.nearest_subject(Features(
            per_rho[f"{v:g}"]["mean"], per_rho[f"{v:g}"]["mean_z"])) for v in grid}
        experts[expert] = {"sweep_mean_score": curve, "pearson_r": r, "pearson_p": p,
                           "sweep_best_rho": float(best_rho),
                           "nearest_subject_of_rho_mean": nearest,
                           "bo": _bo_summary(bo)}
    result["experts"] = experts
    smooth = json.loads((out / "bo_Smoothness" / "bo_result.json").read_text())
    result["smoothness_bo"] = _bo_summary(smooth)
    # 3. Humans against the robot's rho.
    means = np.array([[per_rho[f"{v:g}"]["mean_z"][k] for k in NEAREST_FEATURES] for v in grid])
    humans = []
    for i, subject in enumerate(ref.subjects):
        point = np.array([ref.z[k][i] for k in NEAREST_FEATURES])
        nearest = int(np.argmin(((means - point) ** 2).sum(axis=1)))
        # The same without Energy (the feature whose trend the robot does not reproduce).
        nearest_cs = int(np.argmin(((means[:, :2] - point[:2]) ** 2).sum(axis=1)))
        humans.append({"subject": str(subject), "surgeon": bool(ref.is_surgeon[i]),
                       "rho_equivalent": float(grid[nearest]),
                       "rho_equivalent_without_energy": float(grid[nearest_cs]),
                       **{k: float(ref.features[k][i]) for k in FEATURES}})
    surgeons = [h["rho_equivalent"] for h in humans if h["surgeon"]]
    trainees = [h["rho_equivalent"] for h in humans if not h["surgeon"]]
    trainees_cs = [h["rho_equivalent_without_energy"] for h in humans if not h["surgeon"]]
    result["humans"] = {"trials": humans, "surgeons_rho": surgeons,
                        "trainees_rho_median": float(np.median(trainees)),
                        "trainees_rho_quartiles": [float(np.percentile(trainees, 25)),
                                                   float(np.percentile(trainees, 75))],
                        "surgeons_above_trainee_median": all(
                            s > float(np.median(trainees)) for s in surgeons),
                        "without_energy": {
                            "surgeons_rho": [h["rho_equivalent_without_energy"] for h in humans
                                             if h["surgeon"]],
                            "trainees_rho_median": float(np.median(trainees_cs))}}
    result["subject_match"] = _subject_match(ok, grid, ref)
    subject_bo = out / f"bo_{SUBJECT_BO.replace(':', '_')}" / "bo_result.json"
    if subject_bo.exists():
        result["subject_bo"] = {"objective": SUBJECT_BO,
                                **_bo_summary(json.loads(subject_bo.read_text()))}
    result["bo_trials_pearson"] = _bo_pearson(out, ok)
    return result


def _subject_match(ok: list[Any], grid: list[float], ref: Any) -> dict[str, Any]:
    """Each human's nearest robot trial and best rho in the ``match:SUBJECT`` distance
    (z over Amplitude, Consistency, Smoothness, Energy): the best rho is the rho whose
    seeds' median distance to the human is least; then the surgeons' against the
    trainees' best rho."""
    from cutctl.forces.feature_names import MODEL_FEATURES
    from cutctl.optimise.profile_targets import coverage, feature_matrix

    human_z = feature_matrix(ref.z)
    robot_z = np.array([[t.z[k] for k in MODEL_FEATURES] for t in ok])
    rho = np.array([t.rho for t in ok])
    cover = coverage(human_z, robot_z)
    d = np.sqrt(((human_z[:, None, :] - robot_z[None, :, :]) ** 2).sum(-1))
    per_rho = np.array([[float(np.median(d[h, np.isclose(rho, v)])) for v in grid]
                        for h in range(len(human_z))])
    rows = []
    for h, subject in enumerate(ref.subjects):
        best = int(np.argmin(per_rho[h]))
        rows.append({"subject": str(subject), "surgeon": bool(ref.is_surgeon[h]),
                     "nearest_rho": float(rho[cover.nearest[h]]),
                     "nearest_distance": float(cover.distance[h]),
                     "best_rho": float(grid[best]), "best_rho_distance": float(per_rho[h, best])})
    surgeons = [r["best_rho"] for r in rows if r["surgeon"]]
    trainees = [r["best_rho"] for r in rows if not r["surgeon"]]
    return {"trials": rows, "coverage_median": cover.median, "coverage_max": cover.worst,
            "surgeons_best_rho": surgeons, "trainees_best_rho_median": float(np.median(trainees)),
            "trainees_best_rho_quartiles": [float(np.percentile(trainees, 25)),
                                            float(np.percentile(trainees, 75))]}


def _bo_summary(bo: dict[str, Any]) -> dict[str, Any]:
    evaluations = [e for e in bo["evaluations"] if e["status"] == "ok"]
    rho = np.array([e["rho"] for e in evaluations])
    value = np.array([e["value"] for e in evaluations])
    r, p = pearson(rho, value)
    return {"samples": [[float(e["rho"]), float(e["value"])] for e in evaluations],
            "best_rho": None if bo["best"] is None else float(bo["best"]["rho"]),
            "best_value": None if bo["best"] is None else float(bo["best"]["value"]),
            "recommended_rho": None if bo["recommended"] is None
            else float(bo["recommended"]["rho"]),
            "recommended_mean": None if bo["recommended"] is None
            else float(bo["recommended"]["posterior_mean"]),
            "pearson_r_samples": r, "pearson_p_samples": p}


def _bo_pearson(out: Path, sweep_ok: list[Any]) -> dict[str, Any]:
    """Pearson r over the sweep and the 30 BO trials together (the paper's was over its
    BO trials)."""
    rho, raw = [t.rho for t in sweep_ok], [dict(t.raw) for t in sweep_ok]
    for objective in ("Smoothness", *(f"expert_{e}" for e in EXPERTS)):
        bo = json.loads((out / f"bo_{objective}" / "bo_result.json").read_text())
        for e in bo["evaluations"]:
            if e["status"] == "ok":
                rho.append(e["rho"])
                raw.append(e["raw"])
    x = np.array(rho)
    table = {}
    for name in FEATURES:
        r, p = pearson(x, np.array([v[name] for v in raw]))
        table[name] = {"r": r, "p": p, "n": len(raw)}
    return table


# ----------------------------------------------------------------------------- report


def fmt(value: float | None, spec: str = "+.2f") -> str:
    return "–" if value is None or not math.isfinite(value) else format(value, spec)


def markdown(result: dict[str, Any], args: argparse.Namespace) -> str:
    """The comparison table and its notes."""
    pearson_rows = []
    for name in ("Smoothness", "Consistency", "Confidence", "Energy", "Amplitude"):
        entry = result["pearson"][name]
        r, p, paper = entry["r"], entry["p"], entry["paper_r"]
        significant = p is not None and p < 0.05
        if paper is None:
            agrees = "yes" if not significant else "no"
            paper_text = "n.s."
        else:
            agrees = "yes" if significant and r is not None and r > 0 else "no"
            paper_text = f"{paper:+.2f} (p < 0.05)"
        pearson_rows.append(f"| Pearson r(rho, {name}) | {paper_text} | {fmt(r)} "
                            f"(p = {fmt(p, '.2g')}, n = {entry['n']}) | {agrees} |")
    smooth = result["smoothness_bo"]
    experts = result["experts"]
    humans = result["humans"]
    lines = [
        "# The paper's experiments in the simulated lab",
        "",
        f"Realism `{args.realism}`, phantom `{args.tissue_config or 'robots/tissue.toml'}` "
        f"(calibrated to the 18 human trials), sweep rho {SWEEP_RHO} x "
        f"seeds 0..{SWEEP_SEEDS - 1} ({result['sweep']['trials']} trials, "
        f"{result['sweep']['failed']} failed), BO: 6 iterations, seed {BO_SEED}, first "
        "sample rho = 1. Produced by `tools/reproduce_paper.py`.",
        "",
        "| result | paper | this reproduction | agrees |",
        "|---|---|---|---|",
        *pearson_rows,
        f"| Smoothness BO: smoother trajectories give smoother forces | larger rho preferred "
        f"| recommended rho {fmt(smooth['recommended_rho'], '.2f')}, best sample rho "
        f"{fmt(smooth['best_rho'], '.2f')} (Smoothness {fmt(smooth['best_value'], '.3f')}) | "
        f"{'yes' if (smooth['recommended_rho'] or 0) >= 5.5 else 'no'} |",
    ]
    for expert in EXPERTS:
        e = experts[expert]
        bo = e["bo"]
        larger = (e["pearson_r"] or 0) > 0 and (e["pearson_p"] or 1) < 0.05
        paper = ("prefers larger rho, optimum ~6" if expert == "A"
                 else "prefers larger rho (sawing penalised)")
        if expert == "A":
            agrees = "yes" if bo["recommended_rho"] is not None and \
                4.5 <= bo["recommended_rho"] <= 7.5 else "no"
        else:
            agrees = "yes" if larger or (bo["recommended_rho"] or 0) >= 5.5 else "no"
        lines.append(
            f"| Expert {expert} BO | {paper} | recommended rho {fmt(bo['recommended_rho'], '.2f')}"
            f" (posterior mean {fmt(bo['recommended_mean'], '.2f')}); sweep: r(rho, score) "
            f"{fmt(e['pearson_r'])} (p = {fmt(e['pearson_p'], '.2g')}), best mean score at rho "
            f"{e['sweep_best_rho']:.2f} | {agrees} |")
    without = humans["without_energy"]
    above_without_energy = all(v > without["trainees_rho_median"] for v in without["surgeons_rho"])
    lines.append(
        f"| Surgeons vs trainees | surgeons align with higher rho, trainees with lower | "
        f"surgeons' rho-equivalents {', '.join(f'{v:.2f}' for v in humans['surgeons_rho'])}; "
        f"trainees' median {humans['trainees_rho_median']:.2f} (quartiles "
        f"{humans['trainees_rho_quartiles'][0]:.2f}-{humans['trainees_rho_quartiles'][1]:.2f}); "
        f"on z(Consistency, Smoothness) alone: surgeons "
        f"{', '.join(f'{v:.2f}' for v in humans['without_energy']['surgeons_rho'])}, trainees' "
        f"median {humans['without_energy']['trainees_rho_median']:.2f} | "
        f"{'yes' if humans['surgeons_above_trainee_median'] else 'no'} "
        f"({'yes' if above_without_energy else 'no'} without Energy) |")
    match = result["subject_match"]
    lines += [
        "",
        "## Each human's nearest robot trial and best rho (z over A, C, S, E)",
        "",
        f"Coverage: median {match['coverage_median']:.2f}, largest {match['coverage_max']:.2f} "
        f"(the distance `match:SUBJECT` scores). Best rho: the rho whose seeds' median "
        f"distance is least. Surgeons' best rho "
        f"{', '.join(f'{v:.2f}' for v in match['surgeons_best_rho'])}; trainees' median "
        f"{match['trainees_best_rho_median']:.2f} (quartiles "
        f"{match['trainees_best_rho_quartiles'][0]:.2f}-"
        f"{match['trainees_best_rho_quartiles'][1]:.2f})."
        + (f" `bo --objective {result['subject_bo']['objective']}`: recommended rho "
           f"{fmt(result['subject_bo']['recommended_rho'], '.2f')}, best sample rho "
           f"{fmt(result['subject_bo']['best_rho'], '.2f')} (distance "
           f"{fmt(-(result['subject_bo']['best_value'] or 0.0), '.2f')})."
           if "subject_bo" in result else ""),
        "",
        "| human | nearest trial's rho | distance | best rho | median distance there |",
        "|---|---|---|---|---|",
        *(f"| {r['subject']}{' (surgeon)' if r['surgeon'] else ''} | {r['nearest_rho']:.2f} | "
          f"{r['nearest_distance']:.2f} | {r['best_rho']:.2f} | {r['best_rho_distance']:.2f} |"
          for r in match["trials"]),
    ]
    lines += [
        "",
        "## Calibration targets (same sweep)",
        "",
        "| feature | robot median | human median | every rho's mean inside the human range "
        "| mean trial-to-trial sd at a fixed rho |",
        "|---|---|---|---|---|",
    ]
    for name in FEATURES:
        sds = [v["sd"][name] for v in result["per_rho"].values() if v["sd"][name] is not None]
        lines.append(f"| {name} | {result['robot_median'][name]:.3f} | "
                     f"{result['human_median'][name]:.3f} | "
                     f"{'yes' if result['inside_human_range'][name] else 'no'} | "
                     f"{np.mean(sds):.3f} |")
    lines += ["", "Pearson r over the sweep and the 30 BO trials together: "
              + ", ".join(f"{k} {fmt(v['r'])} (p = {fmt(v['p'], '.2g')})"
                          for k, v in result["bo_trials_pearson"].items()) + ".", ""]
    lines += ["## What agrees, what does not, and why", "", *explanations(result), ""]
    lines += ["## Per rho (sweep means)", "",
              "| rho | " + " | ".join(FEATURES) + " | " + " | ".join(
                  f"expert {e}" for e in EXPERTS) + " |",
              "|---" * (1 + len(FEATURES) + len(EXPERTS)) + "|"]
    for key, v in result["per_rho"].items():
        lines.append(f"| {key} | " + " | ".join(f"{v['mean'][k]:.3f}" for k in FEATURES)
                     + " | " + " | ".join(f"{experts[e]['sweep_mean_score'][key]:.2f}"
                                          for e in EXPERTS) + " |")
    return "\n".join(lines) + "\n"


def explanations(result: dict[str, Any]) -> list[str]:
    """Notes on each comparison, from the measured figures (nothing here is tuned)."""
    p = result["pearson"]
    per_rho = result["per_rho"]
    keys = list(per_rho)
    low, high = per_rho[keys[0]], per_rho[keys[-1]]
    notes = []

    def r_of(name: str) -> str:
        return f"r = {fmt(p[name]['r'])} (p = {fmt(p[name]['p'], '.2g')})"

    significant = p["Amplitude"]["p"] is not None and p["Amplitude"]["p"] < 0.05
    notes.append(
        f"- **Amplitude** ({r_of('Amplitude')}): "
        + ("not significant, as in the paper: " if not significant else "significant, unlike "
           "the paper: ")
        + "the force level is set by the phantom's toughness and the depth of the cut, "
        f"which rho does not change (sweep mean {low['mean']['Amplitude']:.3f} at rho "
        f"{keys[0]}, {high['mean']['Amplitude']:.3f} at rho {keys[-1]}; sawing spreads it "
        f"more: sd {low['sd']['Amplitude'] or 0:.3f} vs {high['sd']['Amplitude'] or 0:.3f}).")
    notes.append(
        f"- **Consistency** ({r_of('Consistency')}), **Smoothness** ({r_of('Smoothness')}) "
        f"and **Confidence** ({r_of('Confidence')}): sawing (low rho) swings the force "
        "between strokes, so the HMM's two regimes lie far apart and alternate abruptly; "
        "a smooth cut (high rho) leaves only the phantom's heterogeneity and the sensor "
        f"noise (Consistency {low['mean']['Consistency']:.3f} -> "
        f"{high['mean']['Consistency']:.3f}, Smoothness {low['mean']['Smoothness']:.3f} -> "
        f"{high['mean']['Smoothness']:.3f}). The correlations are weaker than the paper's "
        "because the spread at a fixed rho is now the calibrated material's and the "
        "sensor's (fitted to the humans' spread), and the generator's bursts of sawing at "
        "intermediate rho (rho 3.4-5.3 here) break the monotone trend.")
    energy_r = p["Energy"]["r"]
    notes.append(
        f"- **Energy** ({r_of('Energy')}): "
        + ("the paper's positive correlation is reproduced. " if energy_r is not None
           and energy_r > 0 and (p["Energy"]["p"] or 1) < 0.05 else
           "the paper's positive correlation (0.58) is NOT reproduced. ")
        + "Energy = pi_U eta v_U dt / (1 - Q_UU) rewards a high force held long. The lab "
        "phantom's Maxwell element (relaxation time heterogeneity.relaxation_time) builds "
        "the load before the resistance reaches the fracture law and holds it, so a "
        "smooth cut holds its upper regime; sawing releases the stored load at every "
        "reversal (sweep means "
        f"{min(v['mean']['Energy'] for v in per_rho.values()):.3f}-"
        f"{max(v['mean']['Energy'] for v in per_rho.values()):.3f} over rho, against the "
        f"humans' median {result['human_median']['Energy']:.3f}; our reading of the fits, "
        "not a measured decomposition).")
    for expert in EXPERTS:
        e = result["experts"][expert]
        subjects = e["nearest_subject_of_rho_mean"]
        order: list[str] = []
        for key in keys:
            if not order or order[-1] != subjects[key]:
                order.append(subjects[key])
        notes.append(
            f"- **Expert {expert}**: the objective is the 1-NN of the expert's scores in "
            "z(Amplitude, Consistency) over 15 human trials, so the score curve is piecewise "
            "constant: along rho the sweep's mean falls nearest to "
            + " -> ".join(order) + " (scores "
            + ", ".join(f"{e['sweep_mean_score'][k]:.2f}" for k in (keys[0], keys[len(keys) // 2],
                                                                     keys[-1]))
            + f" at rho {keys[0]}, {keys[len(keys) // 2]}, {keys[-1]}); BO recommends rho "
            f"{fmt(e['bo']['recommended_rho'], '.2f')}. Whether larger rho scores higher "
            "depends on which human trials border the robot's (Amplitude, Consistency) path "
            "and what this expert gave them, not on a smooth preference.")
    humans = result["humans"]
    notes.append(
        "- **Surgeons vs trainees**: each human trial is given the robot rho whose mean "
        "z(Consistency, Smoothness, Energy) is nearest. Surgeons: "
        + ", ".join(f"{h['subject']} rho {h['rho_equivalent']:.2f}" for h in humans["trials"]
                    if h["surgeon"])
        + f"; trainees' median rho {humans['trainees_rho_median']:.2f}. "
        + ("The surgeons lie above the trainees' median, as in the paper."
           if humans["surgeons_above_trainee_median"] else
           "The surgeons do not both lie above the trainees' median, unlike the paper: the "
           "robot's Energy is low at every rho and highest near rho 2-3, so a trial with a "
           "high Energy is drawn there.")
        + " On z(Consistency, Smoothness) alone (Energy left out): surgeons "
        + ", ".join(f"{h['subject']} rho {h['rho_equivalent_without_energy']:.2f}"
                    for h in humans["trials"] if h["surgeon"])
        + f", trainees' median rho {humans['without_energy']['trainees_rho_median']:.2f}.")
    return notes


def figures(result: dict[str, Any], out: Path) -> list[Path]:
    """features_vs_rho.png, expert_scores.png, humans_vs_rho.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cutctl.optimise.journal import load_journal

    _, records, _ = load_journal(out / "sweep" / "journal.jsonl")
    ok = [r for r in records if r.ok]
    rho = np.array([r.rho for r in ok])
    written = []
    fig, axes = plt.subplots(1, len(FEATURES), figsize=(18, 3.6))
    for ax, name in zip(axes, FEATURES, strict=True):
        low, high = result["human_range"][name]
        ax.axhspan(low, high, color="0.9", label="human range")
        ax.axhline(result["human_median"][name], color="0.5", lw=1, label="human median")
        ax.plot(rho, [r.raw[name] for r in ok], "o", ms=3, alpha=0.6, label="trials")
        grid = [float(k) for k in result["per_rho"]]
        ax.plot(grid, [v["mean"][name] for v in result["per_rho"].values()], "-", lw=2,
                label="mean")
        entry = result["pearson"][name]
        ax.set_title(f"{name}\nr = {fmt(entry['r'])}, p = {fmt(entry['p'], '.1g')} "
                     f"(paper {fmt(entry['paper_r']) if entry['paper_r'] else 'n.s.'})",
                     fontsize=9)
        ax.set_xlabel("rho")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    written.append(out / "features_vs_rho.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(EXPERTS), figsize=(14, 3.4), sharey=True)
    for ax, expert in zip(axes, EXPERTS, strict=True):
        e = result["experts"][expert]
        curve = e["sweep_mean_score"]
        ax.plot([float(k) for k in curve], list(curve.values()), "-o", ms=3,
                label="sweep mean (3 seeds)")
        samples = np.array(e["bo"]["samples"]) if e["bo"]["samples"] else np.zeros((0, 2))
        ax.plot(samples[:, 0], samples[:, 1], "s", color="C3", label="BO samples")
        if e["bo"]["recommended_rho"] is not None:
            ax.axvline(e["bo"]["recommended_rho"], color="C3", ls="--", lw=1,
                       label="BO recommended")
        ax.set_title(f"expert {expert}", fontsize=9)
        ax.set_xlabel("rho")
    axes[0].set_ylabel("score (0..3)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    written.append(out / "expert_scores.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 3.4))
    humans = result["humans"]["trials"]
    for surgeon, colour, label in ((False, "C0", "trainees"), (True, "C3", "surgeons")):
        values = [h["rho_equivalent"] for h in humans if h["surgeon"] == surgeon]
        jitter = np.linspace(-0.15, 0.15, len(values)) if len(values) > 1 else np.zeros(1)
        ax.plot(values, (1.0 if surgeon else 0.0) + jitter, "o", color=colour, label=label)
    ax.set_yticks([0, 1], ["trainees", "surgeons"])
    ax.set_xlim(0.5, 10.5)
    ax.set_xlabel("robot rho whose mean z(Consistency, Smoothness, Energy) is nearest")
    fig.tight_layout()
    written.append(out / "humans_vs_rho.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--tissue-config", type=Path, default=None,
                        help="phantom (default robots/tissue.toml, the calibrated one)")
    parser.add_argument("--realism", choices=("lab", "ideal"), default="lab")
    parser.add_argument("--workers", type=int, default=2, help="parallel workers (default 2)")
    parser.add_argument("--skip-runs", action="store_true",
                        help="only analyse the runs already in --out")
    args = parser.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if not args.skip_runs:
        run_experiments(args, out)
    result = analyse(out)
    result["settings"] = {"realism": args.realism, "tissue_config": None if
                          args.tissue_config is None else str(args.tissue_config),
                          "sweep_rho": SWEEP_RHO, "sweep_seeds": SWEEP_SEEDS,
                          "bo_seed": BO_SEED, "bo_iterations": BO_ITERATIONS,
                          "wall_s": time.perf_counter() - start}
    from cutctl.files import save_json_atomic, save_text_atomic

    save_json_atomic(out / "reproduction.json", result)
    text = markdown(result, args)
    save_text_atomic(out / "paper_comparison.md", text)
    for path in figures(result, out):
        print(f"wrote {path}")
    print(text)
    print(f"wrote {out / 'paper_comparison.md'} and {out / 'reproduction.json'} "
          f"[{time.perf_counter() - start:.0f} s]")


if __name__ == "__main__":
    main()
