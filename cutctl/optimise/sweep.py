"""Trial sweeps over a rho grid × seeds, in parallel, and rho–feature correlations.

Trials run through an injectable trial function ``(rho, seed, TrialSettings) ->
TrialResult`` (default :func:`cutctl.optimise.trial.run_trial`) on one of:

- ``serial``: in this process, one after the other (``--workers 1``);
- ``pool``: a local ``concurrent.futures.ProcessPoolExecutor`` with the
  ``forkserver`` start method where available (else ``spawn``): a fresh
  interpreter state per worker, never a fork of a process holding MuJoCo or
  Ray threads;
- ``ray``: Ray tasks (``ray`` is an optional extra, imported lazily); if Ray is
  already initialised in this process its cluster is used as is.

Every completed trial goes to the journal as it completes (in completion
order); the CSV is written once at the end, sorted by (rho, seed). A failed
trial is recorded with its reason and the sweep goes on; an :class:`InputError`
inside a trial (bad model file...) stops the sweep, the journal keeps what was
done and ``resume`` skips it.
"""

from __future__ import annotations

import csv
import io
import math
import multiprocessing
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.errors import ExecutionRefused, InputError
from cutctl.optimise.journal import (
    STATUS_FAILED,
    Journal,
    JournalRecord,
    make_header,
)
from cutctl.optimise.objectives import FEATURE_NAMES, Z_SUFFIX
from cutctl.optimise.provenance import input_digests
from cutctl.optimise.trial import (
    TrialFunction,
    TrialResult,
    TrialSettings,
    prepare_worker,
    run_trial,
)
from cutctl.skill.rho import RHO_MAX, RHO_MIN

CSV_NAME = "sweep.csv"
CORRELATIONS_NAME = "correlations.json"
FIGURE_NAME = "sweep_features.png"
SIGNIFICANCE = 0.05
# Pearson r of rho against each feature reported by the paper (None: not significant).
PAPER_CORRELATIONS: Mapping[str, float | None] = {
    "Amplitude": None, "Consistency": 0.82, "Smoothness": 0.74, "Energy": 0.58,
    "Confidence": 0.78,
}
BACKENDS = ("serial", "pool", "ray")


@dataclass(frozen=True)
class Task:
    """One trial of the grid: ``index`` = rho position × seeds + seed."""

    index: int
    rho: float
    seed: int


def parse_rho_grid(text: str) -> np.ndarray:
    """Parse ``start:stop:count`` (inclusive, like numpy.linspace) or a single value.

    Raises:
        InputError: Malformed, empty (count < 1), start > stop, count = 1 with
            start ≠ stop, or any value outside [1, 10].
    """
    parts = text.split(":")
    try:
        if len(parts) == 1:
            start = stop = float(parts[0])
            count = 1
        elif len(parts) == 3:
            start, stop = float(parts[0]), float(parts[1])
            count = int(parts[2])
        else:
            raise ValueError
    except ValueError:
        raise InputError(f"--rho '{text}': expected START:STOP:COUNT (e.g. 1:10:19) "
                         "or a single value") from None
    if count < 1:
        raise InputError(f"--rho '{text}': empty range (count must be at least 1)")
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise InputError(f"--rho '{text}': not finite")
    if start > stop:
        raise InputError(f"--rho '{text}': start {start:g} is above stop {stop:g}")
    if count == 1 and start != stop:
        raise InputError(f"--rho '{text}': a count of 1 needs start = stop")
    if start < RHO_MIN or stop > RHO_MAX:
        raise InputError(f"--rho '{text}': rho must lie in [{RHO_MIN:g}, {RHO_MAX:g}]")
    return np.linspace(start, stop, count)


def make_tasks(rhos: Sequence[float] | np.ndarray, seeds: int) -> list[Task]:
    """The grid rho × seeds 0..seeds−1, in (rho, seed) order."""
    if seeds < 1:
        raise InputError(f"--seeds must be at least 1, got {seeds}")
    return [Task(i * seeds + s, float(rho), s) for i, rho in enumerate(rhos)
            for s in range(seeds)]


def default_workers() -> int:
    """os.cpu_count() (1 if unknown)."""
    return os.cpu_count() or 1


def run_sweep(rhos: Sequence[float] | np.ndarray, seeds: int, journal_path: str | Path,
              settings: TrialSettings | None = None, backend: str = "pool",
              workers: int | None = None, ray_address: str = "local",
              trial_fn: TrialFunction = run_trial, resume: bool = False,
              progress: bool = True,
              inputs: Mapping[str, str] | None = None) -> list[JournalRecord]:
    """Run every (rho, seed) trial, journaling each as it completes.

    Args:
        rhos: rho grid.
        seeds: Seeds 0..seeds−1 per rho.
        journal_path: JSONL journal (created, or continued when ``resume``).
        settings: Trial settings (default: ``TrialSettings()``).
        backend: ``"serial"``, ``"pool"`` or ``"ray"``.
        workers: Parallel workers (default os.cpu_count()); Ray: ``num_cpus``
            of a local instance.
        ray_address: ``"local"`` (start a local Ray with ``workers`` CPUs) or the
            address of a running cluster.
        trial_fn: Picklable trial function (top-level function or instance).
        resume: Skip trials already in the journal.
        progress: Show a tqdm progress bar (stderr).
        inputs: Digests of the files the trials read, for the journal header
            (default: :func:`cutctl.optimise.provenance.input_digests` of ``settings``);
            a resume with different ones is refused.

    Returns:
        One record per trial, sorted by index ((rho, seed) order).
    """
    trial_settings = settings if settings is not None else TrialSettings()
    if backend not in BACKENDS:
        raise InputError(f"unknown backend '{backend}' (valid: {', '.join(BACKENDS)})")
    n_workers = default_workers() if workers is None else int(workers)
    if n_workers < 1:
        raise InputError(f"--workers must be at least 1, got {n_workers}")
    tasks = make_tasks(rhos, seeds)
    header = sweep_header(rhos, seeds, trial_settings, trial_fn, inputs)
    path = Path(journal_path)
    journal = Journal.open(path, header, resume)
    with journal:
        by_index = {task.index: task for task in tasks}
        done = {r.index for r in journal.records}
        unknown = done - set(by_index)
        if unknown:
            raise InputError(f"journal {path}: trial index {min(unknown)} is not in this grid")
        pending = [task for task in tasks if task.index not in done]
        bar = _progress_bar(len(tasks), len(done), progress)
        try:
            results = _execute(pending, trial_settings, trial_fn, backend, n_workers,
                               ray_address)
            for task, result in results:
                journal.append(trial_record(task, result))
                bar.update(1)
                if result.status == STATUS_FAILED:
                    bar.set_postfix_str(f"failed: rho={task.rho:.2f} seed={task.seed}",
                                        refresh=False)
        finally:
            bar.close()
        records = sorted(journal.records, key=lambda r: r.index)
    return records


def sweep_header(rhos: Sequence[float] | np.ndarray, seeds: int, settings: TrialSettings,
                 trial_fn: TrialFunction = run_trial,
                 inputs: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The journal header of a sweep (a resume with another one is refused).

    Args:
        rhos: rho grid.
        seeds: Seeds per rho.
        settings: Trial settings.
        trial_fn: The trial function (named in the header).
        inputs: Digests of the files the trials read (default:
            :func:`cutctl.optimise.provenance.input_digests` of ``settings``).
    """
    digests = dict(inputs) if inputs is not None else input_digests(settings)
    return make_header("sweep", {"rho": [float(r) for r in rhos], "seeds": int(seeds),
                                 "trial": settings.to_json(),
                                 "chain": describe_trial_function(trial_fn),
                                 "inputs": digests})


def describe_trial_function(trial_fn: TrialFunction) -> str:
    """Stable name of a trial function (journal header)."""
    name = getattr(trial_fn, "__qualname__", None)
    module = getattr(trial_fn, "__module__", "")
    if name is None:  # a callable instance
        return repr(trial_fn)
    return f"{module}.{name}"


def trial_record(task: Task, result: TrialResult) -> JournalRecord:
    """The journal record of one completed trial of the grid."""
    return JournalRecord(task.index, task.rho, task.seed, result.status, result.reason, None,
                         dict(result.raw), dict(result.z), float(result.wall_s), result.role)


def _progress_bar(total: int, initial: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="sweep", unit="trial", disable=not enabled,
                dynamic_ncols=True)


def _execute(tasks: Sequence[Task], settings: TrialSettings, trial_fn: TrialFunction,
             backend: str, workers: int, ray_address: str,
             ) -> Iterator[tuple[Task, TrialResult]]:
    if not tasks:
        return iter(())
    if backend == "ray":
        return _execute_ray(tasks, settings, trial_fn, workers, ray_address)
    pool_workers = 1 if backend == "serial" else workers
    return ((tasks[position], result) for position, result
            in run_trials([(task, settings) for task in tasks], trial_fn, pool_workers))


def run_trials(jobs: Sequence[tuple[Task, TrialSettings]], trial_fn: TrialFunction = run_trial,
               workers: int = 1) -> Iterator[tuple[int, TrialResult]]:
    """Run trials, each with its own settings, in this process or in a process pool.

    The machinery of :func:`run_sweep` (serial and ``pool`` backends) for callers that
    journal the results themselves, e.g. several sweeps of different settings sharing
    one pool (``cutctl calibrate``). An unexpected exception in a trial is a failed
    trial with its reason; an :class:`InputError` propagates and cancels what has not
    started.

    Args:
        jobs: (task, settings) pairs.
        trial_fn: Picklable trial function.
        workers: 1: one after the other in this process; more: a process pool of at most
            that many long-lived workers (``forkserver``, else ``spawn``), prepared by
            :func:`cutctl.optimise.trial.prepare_worker` for every distinct settings
            when ``trial_fn`` is the real chain.

    Yields:
        (position of the job in ``jobs``, its result), in completion order (jobs
        finishing together: in ``jobs`` order).
    """
    if workers <= 1:
        for position, (task, settings) in enumerate(jobs):
            yield position, _guarded_call(trial_fn, task.rho, task.seed, settings)
        return
    if jobs:
        yield from _execute_pool(jobs, trial_fn, workers)


def _guarded_call(trial_fn: TrialFunction, rho: float, seed: int,
                  settings: TrialSettings) -> TrialResult:
    """Run one trial; an unexpected exception becomes a failed trial (InputError stops, and
    so does ExecutionRefused: the simulated chain returns its refusals as failed trials, a
    robot trial raises one only when the robot is unreachable or not ready)."""
    try:
        return trial_fn(rho, seed, settings)
    except (InputError, ExecutionRefused):
        raise
    except Exception as exc:  # the sweep goes on: record it with its reason
        message = str(exc).splitlines()[0] if str(exc) else ""
        return TrialResult(float(rho), int(seed), STATUS_FAILED,
                           f"error: {type(exc).__name__}: {message}")


def _pool_context() -> Any:
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def _prepare_worker(distinct_settings: Sequence[TrialSettings]) -> None:
    """Pool initializer of the real chain: one BLAS thread per worker (the workers are the
    parallelism, as Ray's OMP_NUM_THREADS=1; idle OpenBLAS threads spinning beside the
    other worker's would only steal its core), then the models, scene and reference data,
    loaded once (:func:`cutctl.optimise.trial.prepare_worker`). A failure is left for the
    trials to report with their reason (an initializer that raises breaks the pool)."""
    try:
        from threadpoolctl import threadpool_limits  # with scikit-learn

        threadpool_limits(1)
    except ImportError:
        pass
    for settings in distinct_settings:
        try:
            prepare_worker(settings)
        except Exception:  # the first trial meets the same error and records it
            pass


def _execute_pool(jobs: Sequence[tuple[Task, TrialSettings]], trial_fn: TrialFunction,
                  workers: int) -> Iterator[tuple[int, TrialResult]]:
    # Workers are long-lived: each keeps its models, scene and reference data (module
    # caches) from trial to trial; the initializer fills them before the first trial.
    distinct: list[TrialSettings] = []
    for _, settings in jobs:
        if settings not in distinct:
            distinct.append(settings)
    warm = trial_fn is run_trial
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)),
                             mp_context=_pool_context(),
                             initializer=partial(_prepare_worker, tuple(distinct)) if warm
                             else None) as pool:
        futures = {pool.submit(_guarded_call, trial_fn, task.rho, task.seed, settings): position
                   for position, (task, settings) in enumerate(jobs)}
        remaining = set(futures)
        try:
            while remaining:
                finished, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                for future in sorted(finished, key=lambda f: futures[f]):
                    yield futures[future], future.result()
        finally:
            for future in remaining:
                future.cancel()


def _execute_ray(tasks: Sequence[Task], settings: TrialSettings, trial_fn: TrialFunction,
                 workers: int, address: str) -> Iterator[tuple[Task, TrialResult]]:
    ray = import_ray()
    owned = False
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        owned = True
    try:
        remote = ray.remote(num_cpus=1)(_guarded_call)
        fn_ref = ray.put(trial_fn)
        settings_ref = ray.put(settings)
        refs = {remote.remote(fn_ref, t.rho, t.seed, settings_ref): t for t in tasks}
        remaining = list(refs)
        while remaining:
            finished, remaining = ray.wait(remaining, num_returns=1)
            for ref in finished:
                yield refs[ref], _ray_result(ray, ref)
    finally:
        if owned:
            ray.shutdown()


def _ray_result(ray: Any, ref: Any) -> TrialResult:
    try:
        return ray.get(ref)
    except Exception as exc:
        cause = getattr(exc, "cause", None)
        if isinstance(cause, InputError):
            raise cause from None
        raise


def import_ray() -> Any:
    """Import ray, or raise InputError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise InputError("--ray needs the optional 'ray' package: "
                         "pip install 'cutctl[ray]' (or 'ray[default]')") from None
    return ray


def csv_columns() -> list[str]:
    """Column names of sweep.csv."""
    return (["index", "rho", "seed", "status", "reason", "wall_s"] + list(FEATURE_NAMES)
            + [name + Z_SUFFIX for name in FEATURE_NAMES])


def sweep_csv_text(records: Iterable[JournalRecord]) -> str:
    """sweep.csv content: one row per trial, raw then z features (empty when failed)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(csv_columns())
    for r in records:
        writer.writerow([r.index, repr(r.rho), r.seed, r.status, r.reason or "",
                         f"{r.wall_s:.3f}"]
                        + [_cell(r.raw.get(name)) for name in FEATURE_NAMES]
                        + [_cell(r.z.get(name)) for name in FEATURE_NAMES])
    return buffer.getvalue()


def _cell(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return ""
    return repr(float(value))


def correlations(records: Sequence[JournalRecord]) -> dict[str, dict[str, Any]]:
    """Pearson r and two-sided p of rho against each raw feature over successful trials.

    The z-scored features are affine in the raw ones, so they have the same r.
    Fewer than 3 usable trials, or a constant feature or rho, give r = p = None.
    """
    table: dict[str, dict[str, Any]] = {}
    for name in FEATURE_NAMES:
        pairs = [(r.rho, r.raw[name]) for r in records
                 if r.ok and name in r.raw and math.isfinite(r.raw[name])]
        r_value, p_value = pearson(np.array([p[0] for p in pairs]),
                                   np.array([p[1] for p in pairs]))
        table[name] = {"n": len(pairs), "r": r_value, "p": p_value,
                       "significant": None if p_value is None else p_value < SIGNIFICANCE,
                       "paper_r": PAPER_CORRELATIONS.get(name),
                       "paper_significant": PAPER_CORRELATIONS.get(name) is not None}
    return table


def pearson(x: np.ndarray, y: np.ndarray) -> tuple[float | None, float | None]:
    """Pearson r of ``x`` and ``y`` and its two-sided p; (None, None) with fewer than 3
    pairs or a constant ``x`` or ``y`` (r undefined)."""
    from scipy.stats import pearsonr

    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None, None
    result = pearsonr(x, y)
    return float(result.statistic), float(result.pvalue)


def correlation_table_text(table: Mapping[str, Mapping[str, Any]]) -> str:
    """Side-by-side text table of measured vs paper correlations."""
    lines = [f"{'feature':<12} {'r':>7} {'p':>10} {'n':>5}   {'paper r':>8}"]
    for name in FEATURE_NAMES:
        entry = table[name]
        r_text = "-" if entry["r"] is None else f"{entry['r']:+.3f}"
        p_text = "-" if entry["p"] is None else f"{entry['p']:.2g}"
        paper = entry["paper_r"]
        paper_text = "n.s." if paper is None else f"{paper:+.2f}"
        lines.append(f"{name:<12} {r_text:>7} {p_text:>10} {entry['n']:>5}   {paper_text:>8}")
    return "\n".join(lines)

