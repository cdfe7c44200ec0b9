"""Per-tick cost of the fci executor over an excision on franky-sim, both control modes.

Usage::

    python tools/fci_bench.py [--host HOST] [--trajectory trajectories/example.npz]
                              [--modes position,torque] [--sim-cpu 1 --cutctl-cpu 0]

Without ``--host`` it starts ``franky-sim -s mujoco`` pinned to ``--sim-cpu``
(``taskset``), reads the address it announces, and stops it after. Each mode runs
``cutctl execute TRAJ --robot HOST --robot-model fr3 --control MODE --no-realtime --yes``
pinned to ``--cutctl-cpu`` (a real FCI host runs the simulator's part on the robot), and
prints from its report: cutctl's own tick (the executor's tick + writeOnce) median,
p99, p99.9 and maximum [us], the parts (tick, Model, writeOnce), lost cycles, the
command success rate, the approach and excision ticks, and the load average before and
after (the machine may be shared: quote medians, note the load). The 1 ms cycle is the
budget; a real FCI leaves the callback about 300 us of it.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ANNOUNCEMENT = re.compile(r"Connect to the server using '([0-9.]+)'")


def pinned(cpu: int | None, command: list[str]) -> list[str]:
    if cpu is None or shutil.which("taskset") is None:
        return command
    return ["taskset", "-c", str(cpu), *command]


def start_sim(cpu: int | None) -> tuple[str, subprocess.Popen[str]]:
    exe = shutil.which("franky-sim")
    command = [exe, "-s", "mujoco"] if exe else [sys.executable, "-m",
                                                   "franky_sim.run_server", "-s", "mujoco"]
    process = subprocess.Popen(pinned(cpu, command), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True,
                               env=dict(os.environ, PYTHONUNBUFFERED="1"),
                               start_new_session=True)
    assert process.stdout is not None
    for line in process.stdout:
        match = ANNOUNCEMENT.search(line)
        if match:
            threading.Thread(target=lambda: [None for _ in process.stdout or ()],
                             daemon=True).start()
            return match.group(1), process
    raise RuntimeError("franky-sim did not announce its address")


def run_mode(host: str, trajectory: Path, control: str, cpu: int | None) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="fci_bench_") as tmp:
        out = Path(tmp) / "run"
        command = [sys.executable, "-m", "cutctl.cli", "execute", str(trajectory), "--out",
                   str(out), "--robot", host, "--robot-model", "fr3", "--control", control,
                   "--no-realtime", "--yes", "--no-plots", "--quiet"]
        code = subprocess.run(pinned(cpu, command), check=False).returncode
        report = json.loads((out / "report.json").read_text())
    if code != 0:
        print(f"{control}: exit {code}: {report.get('error')}")
    return report


def line(label: str, stats: dict[str, float]) -> str:
    return (f"{label} median {stats['median']:7.1f}  p99 {stats['p99']:7.1f}  p99.9 "
            f"{stats['p99.9']:7.1f}  max {stats['max']:8.1f} us")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default=None)
    parser.add_argument("--trajectory", type=Path, default=ROOT / "trajectories" / "example.npz")
    parser.add_argument("--modes", default="position,torque")
    parser.add_argument("--sim-cpu", type=int, default=1)
    parser.add_argument("--cutctl-cpu", type=int, default=0)
    parser.add_argument("--no-pin", action="store_true", help="no taskset (a loaded machine "
                        "can starve a pinned simulator past libfranka's 1 s timeout)")
    args = parser.parse_args()
    if args.no_pin:
        args.sim_cpu = args.cutctl_cpu = None
    process = None
    host = args.host
    if host is None:
        host, process = start_sim(args.sim_cpu)
    try:
        for control in args.modes.split(","):
            load_before = os.getloadavg()
            report = run_mode(host, args.trajectory, control, args.cutctl_cpu)
            fci = report.get("execution", {}).get("fci") or report.get(
                "error_details", {}).get("fci")
            if not fci:
                print(f"{control}: no fci section ({report.get('error')})")
                continue
            ticks = fci["tick_us"]
            rate = fci["command_success_rate"]
            print(f"{control}: {fci['ticks']} ticks ({fci['approach']['ticks']} approach), "
                  f"client {fci['client']['package']} {fci['client']['version']}, load "
                  f"{load_before[0]:.2f} -> {os.getloadavg()[0]:.2f} (1 min), cpus sim "
                  f"{args.sim_cpu if process else '-'} / cutctl {args.cutctl_cpu}")
            print("  " + line("own     ", ticks["own"]))
            print("  " + line("tick    ", ticks["control"]))
            if control == "torque":
                print("  " + line("Model   ", ticks["model"]))
            print("  " + line("writeOnce", ticks["write"]))
            print(f"  lost cycles {fci['lost_cycles']}, success rate min "
                  f"{rate['min_whole_session']}, status {report['status']}")
    finally:
        if process is not None:
            os.kill(process.pid, signal.SIGINT)  # its own clean shutdown first
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
