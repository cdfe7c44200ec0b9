#!/usr/bin/env python3
"""Benchmark of ``cutctl execute`` on the shipped example trajectory (issue 8's figures).

Prints (no assertions; the machine is shared, so every figure is a median and the
load average is printed with it):

1. IK time per step of both backends (Pinocchio + daqp, Pinocchio + OSQP, mink + daqp,
   and Pinocchio + daqp through the Python step, ``CUTCTL_IK_KERNEL=python``), median
   and p99 [µs], run in turn (A B C D A B C D ...) in one process on the same timed
   trajectory, the step that ran (C kernel or Python), the mink / Pinocchio ratio of
   medians, the compiled / Python step ratio and the accuracy of each;
2. the simulation loop's cost per tick split by part (from the report's
   ``timing.loop_us_per_tick``, the executor's ``part_ns``) plus the offline plan
   amortised per tick [µs], the loop's and the whole in-process execute's real-time
   factors (warm process, plots included);
3. the whole process ``python -m cutctl.cli execute trajectories/example.npz --out DIR``
   (interpreter start-up, imports, plots): wall time and peak RSS of each of N runs
   (``os.wait4``), median, and the real-time factor of the median, and the medians of
   where each run's time went, from its report.json (start-up and exit, the command's
   imports and set-up, plan, IK, simulation, the rest of the pipeline, the outputs);
4. scaling: trajectories 1×, 4× and 16× as long as the example (the cut run forwards,
   then backwards, then forwards ...: a continuous palindrome over the same path), each
   executed by the command line (``--no-plots``) in its own process: wall time, peak
   RSS, simulated time, wall time per simulated second, and the log's size
   (the in-memory arrays) in MB per simulated minute.

Before sections 3 and 4 the package's modules under the root are byte-compiled
(``compileall``, into their ``__pycache__``, as ``pip install`` does and as any
interpreter does on a first import unless ``PYTHONDONTWRITEBYTECODE`` is set: this
development machine sets it, so a checkout there recompiled every module in every
process, ~0.1 s of the whole process). ``--bytecode as-is`` skips that; the line printed
says how many modules had no up-to-date bytecode.

``--root DIR`` runs the checkout at DIR instead of the one this file is in (e.g. a
``git worktree`` of an older commit, for "before" figures): its package is imported
and its command line is run from DIR. The code before the execute/robot split (the
pipeline in ``cutctl.sim.execute``) is supported for that purpose.

Usage: python tools/bench_execute.py [--root DIR] [--repeats 3] [--process-runs 3]
       [--skip ik,execute,process,scaling] [--bytecode compiled|as-is]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

SCALES = (1, 4, 16)
SECTIONS = ("ik", "execute", "process", "scaling")


def _load_api() -> dict[str, Any]:
    """The pipeline's entry points, in the current layout or the one before the split."""
    import cutctl.ik as ik
    import cutctl.report.errors as report_errors
    import cutctl.robot.limits as robot_limits
    import cutctl.robot.panda as robot_panda
    import cutctl.spatial as spatial
    import cutctl.trajectory as trajectory

    api: dict[str, Any] = {
        "IKSettings": ik.IKSettings, "make_backend": ik.make_backend,
        "track_pose_trajectory": ik.track_pose_trajectory,
        "pose_errors": report_errors.pose_errors,
        "CONTROL_PERIOD_S": robot_limits.CONTROL_PERIOD_S,
        "load_panda_model": robot_panda.load_panda_model,
        "quaternion_to_matrix": spatial.quaternion_to_matrix,
        "Trajectory": trajectory.Trajectory, "load_trajectory": trajectory.load_trajectory,
        "save_trajectory": trajectory.save_trajectory,
    }
    try:
        import cutctl.execute.outputs as outputs
        import cutctl.execute.pipeline as pipeline
        import cutctl.robot.scene as scene
    except ImportError:  # the layout of the "before" commit
        import cutctl.sim.execute as pipeline  # type: ignore[no-redef]
        import cutctl.sim.outputs as outputs  # type: ignore[no-redef]
        import cutctl.sim.scene as scene  # type: ignore[no-redef]
    api.update(ExecuteOptions=pipeline.ExecuteOptions,
               execute_trajectory=pipeline.execute_trajectory,
               plan_motion=pipeline.plan_motion, write_outputs=outputs.write_outputs,
               build_scene=scene.build_scene)
    return api


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (5 min {five:.2f}) on {os.cpu_count()} CPUs"


def bench_ik(api: dict[str, Any], trajectory_path: Path, repeats: int) -> dict[str, float]:
    """Median IK step per backend [µs], the backends run in turn ``repeats`` times."""
    panda, scene = api["load_panda_model"](), api["build_scene"]()
    timed = api["plan_motion"](api["load_trajectory"](trajectory_path), panda, None)
    origin = scene.config.phantom_position
    rotations = api["quaternion_to_matrix"](timed.quaternion)
    pose_cmd = np.concatenate([timed.position, timed.quaternion], axis=1)
    # (backend, solver, CUTCTL_IK_KERNEL while the backend is built: "" = as set)
    variants = (("pinocchio", "daqp", ""), ("pinocchio", "osqp", ""), ("mink", "daqp", ""),
                ("pinocchio", "daqp", "python"))
    labels = [f"{n}-{s}" + ("-pystep" if k else "") for n, s, k in variants]
    times: dict[str, list[np.ndarray]] = {label: [] for label in labels}
    accuracy: dict[str, tuple[float, float]] = {}
    kernels: dict[str, str] = {}
    for _ in range(repeats):
        for (name, solver, kernel), label in zip(variants, labels, strict=True):
            previous = os.environ.get("CUTCTL_IK_KERNEL")
            if kernel:
                os.environ["CUTCTL_IK_KERNEL"] = kernel
            try:
                backend = api["make_backend"](name, panda=panda, scene=scene,
                                              settings=api["IKSettings"](solver=solver))
            finally:
                if kernel and previous is None:
                    del os.environ["CUTCTL_IK_KERNEL"]
                elif kernel and previous is not None:
                    os.environ["CUTCTL_IK_KERNEL"] = previous
            result = api["track_pose_trajectory"](
                backend, timed.position + origin, rotations, timed.linear_velocity,
                timed.angular_velocity, panda.q_home, api["CONTROL_PERIOD_S"])
            kernels[label] = str(getattr(result, "kernel", "python"))
            times[label].append(np.asarray(result.solve_us, dtype=float))
            reached = np.concatenate([result.pose_ik[:, :3] - origin, result.pose_ik[:, 3:]],
                                     axis=1)
            errors = api["pose_errors"](pose_cmd, reached)
            accuracy[label] = (float(errors.position.max() * 1e3),
                               float(np.degrees(errors.orientation.max())))
    print(f"1. IK over the timed example: {len(timed.t)} steps at 1 kHz, {repeats} run(s) of "
          f"each backend in turn; {_load()}")
    print(f"  {'backend':<23} {'step':>6} {'median us':>10} {'p99 us':>8} {'max mm':>10} "
          f"{'max deg':>10}")
    medians: dict[str, float] = {}
    for label, runs in times.items():
        solve = np.concatenate(runs)
        medians[label] = float(np.median([np.median(r) for r in runs]))
        print(f"  {label:<23} {kernels[label]:>6} {medians[label]:>10.2f} "
              f"{np.percentile(solve, 99):>8.1f} {accuracy[label][0]:>10.2e} "
              f"{accuracy[label][1]:>10.2e}")
    ratio = medians["mink-daqp"] / medians["pinocchio-daqp"]
    print(f"  ratio of medians mink / pinocchio-daqp: {ratio:.2f} (target >= 6); "
          f"pinocchio-osqp / pinocchio-daqp: "
          f"{medians['pinocchio-osqp'] / medians['pinocchio-daqp']:.2f}; "
          f"mink / pinocchio-daqp-pystep: "
          f"{medians['mink-daqp'] / medians['pinocchio-daqp-pystep']:.2f}; "
          f"Python step / {kernels['pinocchio-daqp']} step: "
          f"{medians['pinocchio-daqp-pystep'] / medians['pinocchio-daqp']:.2f}")
    return {"ik_pinocchio_us": medians["pinocchio-daqp"], "ik_mink_us": medians["mink-daqp"],
            "ik_ratio": ratio}


def bench_execute(api: dict[str, Any], trajectory_path: Path, repeats: int) -> None:
    """Loop cost per part and real-time factors of warm in-process executions."""
    trajectory = api["load_trajectory"](trajectory_path)
    panda, scene = api["load_panda_model"](), api["build_scene"]()
    api["execute_trajectory"](trajectory, panda=panda, scene=scene)  # warm-up
    rows: list[dict[str, float]] = []
    result: Any = None
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            result = api["execute_trajectory"](trajectory, api["ExecuteOptions"](),
                                               panda=panda, scene=scene)
            api["write_outputs"](result, Path(tmp), plots=True)
            total = time.perf_counter() - start
        timing = result.report["timing"]
        ticks = len(result.log["t"])
        row = {f"loop:{part}": us for part, us in timing["loop_us_per_tick"].items()}
        row["loop:timing (plan)"] = timing["stages"]["plan_s"] / ticks * 1e6
        row.update(rtf_loop=timing["realtime_factor"], rtf_total=timing["sim_s"] / total,
                   total_s=total, plan_s=timing["stages"]["plan_s"],
                   ik_s=timing["stages"]["ik_s"], sim_s=timing["stages"]["sim_s"],
                   outputs_s=total - timing["stages"]["total_s"])
        rows.append(row)
    med = {key: float(np.median([r[key] for r in rows])) for key in rows[0]}
    parts = [key for key in rows[0] if key.startswith("loop:")]
    print(f"\n2. execute of the example in a warm process: {result.report['timing']['sim_s']:.2f}"
          f" s simulated, {repeats} run(s), medians; {_load()}")
    print("  loop cost per tick [us]: " + ", ".join(f"{p[5:]} {med[p]:.2f}" for p in parts)
          + f"; sum {sum(med[p] for p in parts):.2f}")
    print(f"  stages [s]: plan {med['plan_s']:.3f}, IK {med['ik_s']:.3f}, "
          f"simulation {med['sim_s']:.3f}, outputs+plots {med['outputs_s']:.3f}, "
          f"total {med['total_s']:.3f}")
    loop = result.report.get("execution", {}).get("loop", "python")
    print(f"  real-time factor: simulation loop x{med['rtf_loop']:.1f} (target >= 60), "
          f"whole in-process execute x{med['rtf_total']:.1f}; the tick ran in {loop}")
    if loop == "c":  # the same execution through the Python reference loop, in turn
        python_rows = []
        for _ in range(repeats):
            os.environ["CUTCTL_LOOP"] = "python"
            try:
                reference = api["execute_trajectory"](trajectory, api["ExecuteOptions"](),
                                                      panda=panda, scene=scene)
            finally:
                del os.environ["CUTCTL_LOOP"]
            python_timing = reference.report["timing"]
            python_rows.append({"rtf": python_timing["realtime_factor"],
                                **python_timing["loop_us_per_tick"]})
        py = {key: float(np.median([r[key] for r in python_rows])) for key in python_rows[0]}
        loop_parts = [p[5:] for p in parts if p != "loop:timing (plan)"]
        print("  the Python reference loop, same run: per tick [us] "
              + ", ".join(f"{p} {py[p]:.2f}" for p in loop_parts)
              + f"; sum {sum(py[p] for p in loop_parts):.2f}; x{py['rtf']:.1f} real time; "
              f"C / Python speed {med['rtf_loop'] / py['rtf']:.1f}x")


# The children are started by a small launcher process made before this benchmark grows:
# Linux counts, in a child's peak RSS (ru_maxrss), the memory of the process it was
# forked or vforked from until its exec, so children of this ~400 MB process would all
# report >= 400 MB. The launcher (a bare interpreter, ~10 MB) forks them instead.
_LAUNCHER = r"""
import json, os, subprocess, sys, time
for line in sys.stdin:
    job = json.loads(line)
    start = time.perf_counter()
    child = subprocess.Popen(job["command"], cwd=job["cwd"], env=job["env"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    print(json.dumps([wall, usage.ru_maxrss / 1024.0, os.waitstatus_to_exitcode(status)]),
          flush=True)
"""
_launcher: subprocess.Popen[str] | None = None


def start_launcher() -> None:
    """Start the launcher now, while this process is small (see :data:`_LAUNCHER`)."""
    global _launcher
    _launcher = subprocess.Popen([sys.executable, "-c", _LAUNCHER], stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, text=True)


def _run_process(command: list[str], cwd: Path) -> tuple[float, float, int]:
    """Wall time [s], peak RSS [MB] and exit code of one child process (by the launcher)."""
    if _launcher is None or _launcher.stdin is None or _launcher.stdout is None:
        start_launcher()
    assert _launcher is not None and _launcher.stdin is not None and _launcher.stdout is not None
    env = dict(os.environ, PYTHONPATH=str(cwd))
    _launcher.stdin.write(json.dumps({"command": command, "cwd": str(cwd), "env": env}) + "\n")
    _launcher.stdin.flush()
    wall, peak_mb, code = json.loads(_launcher.stdout.readline())
    return float(wall), float(peak_mb), int(code)


def _process_parts(wall: float, report_path: Path) -> dict[str, float]:
    """Where one whole-process run's wall time went, from its report.json [s]:
    interpreter start-up and the CLI's import (the process's wall minus the command's),
    the command's imports and set-up before the pipeline, plan, IK, simulation, the rest
    of the pipeline (checks, margins, report), and the outputs (log, figures, strip)."""
    import json

    try:
        timing = json.loads(report_path.read_text()).get("timing", {})
    except (OSError, ValueError):
        return {}
    stages = timing.get("stages", {})
    command = timing.get("command_wall_s")
    if command is None or "total_s" not in stages or "outputs_s" not in stages:
        return {}
    pipeline = stages["total_s"]
    known = sum(stages.get(k, 0.0) for k in ("plan_s", "ik_s", "sim_s"))
    return {"start-up": wall - command, "imports+setup": command - pipeline - stages["outputs_s"],
            "plan": stages.get("plan_s", 0.0), "IK": stages.get("ik_s", 0.0),
            "simulation": stages.get("sim_s", 0.0), "pipeline rest": pipeline - known,
            "outputs": stages["outputs_s"], "(keyframes)": stages.get("keyframes_s", 0.0),
            "(keyframes ahead)": stages.get("keyframes_ahead_s", 0.0)}


def _stale_modules(package: Path) -> int:
    """Modules under ``package`` without up-to-date bytecode (``__pycache__``)."""
    import importlib.util

    stale = 0
    for source in package.rglob("*.py"):
        cached = Path(importlib.util.cache_from_source(str(source)))
        if not cached.exists() or cached.stat().st_mtime < source.stat().st_mtime:
            stale += 1
    return stale


def prepare_bytecode(root: Path, mode: str) -> None:
    """Byte-compile the root's package (``mode == "compiled"``) and say what was there."""
    import compileall

    package = root / "cutctl"
    stale = _stale_modules(package)
    total = sum(1 for _ in package.rglob("*.py"))
    if mode == "compiled":
        compileall.compile_dir(str(package), quiet=1)
        print(f"\nbytecode: {stale} of {total} modules under {package} had none up to date; "
              f"compiled (as pip install does); PYTHONDONTWRITEBYTECODE="
              f"{os.environ.get('PYTHONDONTWRITEBYTECODE', '')!r}")
    else:
        print(f"\nbytecode as is: {stale} of {total} modules under {package} have none up to "
              f"date (each process compiles them); PYTHONDONTWRITEBYTECODE="
              f"{os.environ.get('PYTHONDONTWRITEBYTECODE', '')!r}")


def bench_process(root: Path, runs: int, sim_s: float) -> float:
    """Median wall time of the whole ``cutctl execute`` process [s] (one warm-up run)."""
    walls, peaks = [], []
    parts: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, "-m", "cutctl.cli", "execute",
                   str(root / "trajectories" / "example.npz"), "--out", tmp, "--quiet"]
        _run_process(command, root)  # warm-up (page cache)
        for _ in range(runs):
            wall, peak, code = _run_process(command, root)
            if code != 0:
                print(f"  (exit code {code})")
            walls.append(wall)
            peaks.append(peak)
            parts.append(_process_parts(wall, Path(tmp) / "report.json"))
    median = statistics.median(walls)
    print(f"\n3. whole process `cutctl execute trajectories/example.npz --out DIR` (start-up, "
          f"imports, plots), {runs} run(s) after a warm-up; {_load()}")
    print(f"  wall [s]: {', '.join(f'{w:.2f}' for w in walls)}; median {median:.2f} "
          f"(x{sim_s / median:.1f} real time for {sim_s:.1f} s simulated; target <= 1.8 s, "
          f">= x8); peak RSS median {statistics.median(peaks):.0f} MB")
    if parts and all(parts):
        print("  medians [s]: " + ", ".join(
            f"{key} {statistics.median(p[key] for p in parts):.2f}" for key in parts[0])
            + " ((keyframes): the strip from the request to its PNG, in its worker while"
            " the figures are drawn; (keyframes ahead): its renderer, made while the"
            " pipeline ran)")
    return median


def _palindrome(api: dict[str, Any], trajectory: Any, times: int) -> Any:
    """``times`` passes over the trajectory's path, alternately forwards and backwards."""
    t, position, quaternion = trajectory.t, trajectory.position, trajectory.quaternion
    ts, ps, qs = [t], [position], [quaternion]
    for k in range(1, times):
        order = slice(None, None, -1) if k % 2 else slice(None)
        ts.append(ts[-1][-1] + (t[1:] - t[0]))
        ps.append(position[order][1:])
        qs.append(quaternion[order][1:])
    return api["Trajectory"](t=np.concatenate(ts), position=np.concatenate(ps),
                             quaternion=np.concatenate(qs), rho=trajectory.rho,
                             seed=trajectory.seed)


def bench_scaling(api: dict[str, Any], root: Path, trajectory_path: Path) -> None:
    """Time and peak memory of 1x, 4x, 16x the example, one process each."""
    import json

    trajectory = api["load_trajectory"](trajectory_path)
    print(f"\n4. scaling: the example's path 1x, 4x, 16x (forwards, backwards, ...), "
          f"`cutctl execute --no-plots` in its own process each; {_load()}")
    print(f"  {'size':>5} {'sim s':>7} {'wall s':>7} {'wall/sim s':>10} {'peak MB':>8} "
          f"{'log MB':>7} {'log MB/sim min':>14}")
    with tempfile.TemporaryDirectory() as tmp:
        for scale in SCALES:
            path = Path(tmp) / f"example_x{scale}.npz"
            api["save_trajectory"](path, _palindrome(api, trajectory, scale))
            out = Path(tmp) / f"run_x{scale}"
            wall, peak, code = _run_process(
                [sys.executable, "-m", "cutctl.cli", "execute", str(path), "--out", str(out),
                 "--quiet", "--no-plots"], root)
            if code != 0:
                print(f"  {scale:>4}x exit code {code}")
                continue
            report = json.loads((out / "report.json").read_text())
            sim_s = float(report["timing"]["sim_s"])
            with np.load(out / "log.npz") as log:
                log_mb = sum(log[key].nbytes for key in log.files) / 1e6
            print(f"  {scale:>4}x {sim_s:>7.1f} {wall:>7.2f} {wall / sim_s:>10.4f} "
                  f"{peak:>8.0f} {log_mb:>7.1f} {log_mb / (sim_s / 60.0):>14.2f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1],
                        help="checkout to benchmark (default: this one)")
    parser.add_argument("--repeats", type=int, default=3, help="IK and execute runs")
    parser.add_argument("--process-runs", type=int, default=3, help="whole-process runs")
    parser.add_argument("--skip", default="", help=f"comma-separated of {', '.join(SECTIONS)}")
    parser.add_argument("--bytecode", choices=("compiled", "as-is"), default="compiled",
                        help="byte-compile the package before the process runs (default) "
                             "or leave it as it is")
    args = parser.parse_args()
    start_launcher()  # before this process imports and allocates (peak RSS of children)
    root = args.root.resolve()
    sys.path.insert(0, str(root))
    skip = {s for s in args.skip.split(",") if s}
    api = _load_api()
    import cutctl

    print(f"cutctl from {Path(cutctl.__file__).parent}")
    example = root / "trajectories" / "example.npz"
    if "ik" not in skip:
        bench_ik(api, example, args.repeats)
    if "execute" not in skip:
        bench_execute(api, example, args.repeats)
    if "process" not in skip or "scaling" not in skip:
        prepare_bytecode(root, args.bytecode)
    if "process" not in skip:
        timed = api["plan_motion"](api["load_trajectory"](example), api["load_panda_model"](),
                                   None)
        sim_s = float(timed.t[-1] - timed.t[0]) + api["CONTROL_PERIOD_S"]
        bench_process(root, args.process_runs, sim_s)
    if "scaling" not in skip:
        bench_scaling(api, root, example)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
