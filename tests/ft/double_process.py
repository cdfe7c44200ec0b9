"""The RDT double as a child process (``python -m tests.ft.rdt_double``): for tests/ft and
tests/fci (and the robot trials' tests)."""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 60.0  # [s] a Python start-up on a loaded machine


@dataclass
class DoubleProcess:
    """A running double: its port, its process and the lines it printed."""

    port: int
    process: subprocess.Popen[str]
    lines: queue.Queue[str]

    def wait_for(self, prefix: str, timeout_s: float) -> str:
        """The next printed line starting with ``prefix`` (TimeoutError after timeout_s)."""
        while True:
            try:
                line = self.lines.get(timeout=timeout_s)
            except queue.Empty:
                raise TimeoutError(f"the RDT double printed no {prefix!r}") from None
            if line.startswith(prefix):
                return line


@contextlib.contextmanager
def rdt_double(*args: str) -> Iterator[DoubleProcess]:
    """Start the double with ``args``, yield it, stop it by its pid (SIGTERM: it saves)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT),
                                                        os.environ.get("PYTHONPATH")])))
    process = subprocess.Popen([sys.executable, "-m", "tests.ft.rdt_double", *args],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               env=env, cwd=ROOT)
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        assert process.stdout is not None
        for line in process.stdout:
            lines.put(line.strip())

    threading.Thread(target=read, daemon=True).start()
    double = DoubleProcess(0, process, lines)
    try:
        line = double.wait_for("RDT double on ", START_TIMEOUT_S)
        double.port = int(line.rsplit(":", 1)[1])
        yield double
    finally:
        if process.poll() is None:
            os.kill(process.pid, signal.SIGTERM)
            try:
                process.wait(10.0)
            except subprocess.TimeoutExpired:
                os.kill(process.pid, signal.SIGKILL)
                process.wait(10.0)
