"""Per-tick cost of the fci executor against franky-sim, both control modes.

Usage::

    python tools/fci_bench.py [--host 127.0.0.1] [--seconds 3]

Without ``--host`` it starts ``franky-sim -s mujoco`` (loopback) and stops it after.
The robot holds its current configuration for ``--seconds`` of robot time in each mode
(``FciExecutor`` with a constant reference, the same hot loop as an excision). Printed
per mode: the executor's own cost per tick [us] (state copy + command, and libfranka's
writeOnce), median and p99, the command success rate, lost cycles and the load average
(franky-sim and the benchmark share the machine's cores; the 1 ms cycle is the budget).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import threading
from dataclasses import replace

import numpy as np

from cutctl.fci.connection import connect
from cutctl.fci.executor import FciExecutor, FciSettings
from cutctl.robot.execution import JointReference
from cutctl.robot.limits import FR3_JOINT_LIMITS
from cutctl.robot.panda import load_panda_model


def start_sim() -> tuple[str, subprocess.Popen[str]]:
    process = subprocess.Popen(["franky-sim", "-s", "mujoco"], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True,
                               env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert process.stdout is not None
    for line in process.stdout:
        match = re.search(r"Connect to the server using '([0-9.]+)'", line)
        if match:
            threading.Thread(target=lambda: [None for _ in process.stdout or ()],
                             daemon=True).start()
            return match.group(1), process
    raise RuntimeError("franky-sim did not announce its address")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default=None)
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    process = None
    host = args.host
    if host is None:
        host, process = start_sim()
    try:
        robot = connect(host, realtime=False)  # probed first: a silent --host fails in 3 s
        q0 = np.asarray(robot.read_once().q)
        del robot
        m = round(args.seconds * 1000)
        zeros = np.zeros((m, 7))
        reference = JointReference(np.arange(m) * 1e-3, np.tile(q0, (m, 1)), zeros, zeros)
        panda = replace(load_panda_model(), limits=FR3_JOINT_LIMITS)
        print(f"franky-sim at {host}; {m} ticks per mode; load average "
              f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        for control in ("position", "torque"):
            executor = FciExecutor(host, panda, FciSettings(control=control, realtime=False))
            fci = executor.run(reference).report["fci"]
            own, ctl, mod, wr = (fci["tick_us"][k] for k in ("own", "control", "model",
                                                              "write"))
            print(f"{control:8s} own median {own['median']:6.1f} us  p99 {own['p99']:6.1f} us "
                  f"(control {ctl['median']:.1f}/{ctl['p99']:.1f}, Model "
                  f"{mod['median']:.1f}/{mod['p99']:.1f}, writeOnce "
                  f"{wr['median']:.1f}/{wr['p99']:.1f})  success rate min "
                  f"{fci['command_success_rate']['min']:.3f}  lost cycles {fci['lost_cycles']}"
                  f"  p99/1 ms = {own['p99'] / 1000:.3f}")
    finally:
        if process is not None:
            process.send_signal(signal.SIGINT)  # its own clean shutdown first
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
