"""The output workers' common life cycle: prepare at once, answer on request."""

from __future__ import annotations

import os
import time

from cutctl.execute.worker import PREPARATION_NICENESS, Worker


def _niceness_and_pid() -> tuple[int, int]:
    return os.nice(0), os.getpid()


def _echo(state: tuple[int, int], payload: str) -> tuple[int, int, str]:
    time.sleep(0.05)
    return (*state, payload)


def test_the_child_prepares_niced_and_answers_with_both_wall_times() -> None:
    worker = Worker("test worker", _niceness_and_pid, _echo, None,
                    niceness=PREPARATION_NICENESS)
    worker.submit("payload")
    answer = worker.collect()
    worker.close()
    niceness, pid, payload = answer.result
    assert payload == "payload" and pid == worker.process.pid != os.getpid()
    assert niceness == min(19, os.nice(0) + PREPARATION_NICENESS)
    assert 0.05 <= answer.seconds < 30.0 and answer.ahead_seconds >= 0.0
    assert worker.process.exitcode == 0
