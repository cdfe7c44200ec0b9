"""The output workers' common life cycle: prepare at once, answer on request."""

from __future__ import annotations

import contextlib
import os
import signal
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

import cutctl.execute.worker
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


def _nothing() -> bool:
    return True


def _hang(state: bool, payload: float) -> None:
    time.sleep(payload)


def test_a_child_that_does_not_answer_is_stopped_after_the_timeout() -> None:
    worker = Worker("test worker", _nothing, _hang, None)
    worker.submit(60.0)
    start = time.monotonic()
    with pytest.raises(TimeoutError, match=r"did not answer within 0\.5 s"):
        worker.collect(timeout_s=0.5)
    assert time.monotonic() - start < 20.0
    assert not worker.process.is_alive()
    worker.close()  # idempotent after the timeout


def _length(state: bool, payload: bytes) -> int:
    return len(payload)


def test_a_stuck_child_that_never_reads_a_large_request_is_killed(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A request larger than the connection's buffer is only sent as the child reads it, and a
    child stuck where no signal handler runs (here: SIGSTOP; a hung driver call alike)
    ignores SIGTERM: the timeout covers the sending, and close() kills it after a grace."""
    monkeypatch.setattr(cutctl.execute.worker, "TERMINATE_GRACE_S", 0.5)
    worker = Worker("test worker", _nothing, _length, None)
    os.kill(worker.process.pid, signal.SIGSTOP)
    worker.submit(bytes(4 << 20))  # 4 MB: far over the socketpair's buffer
    start = time.monotonic()
    try:
        with pytest.raises(TimeoutError, match=r"did not answer within 0\.5 s"):
            worker.collect(timeout_s=0.5)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(worker.process.pid, signal.SIGCONT)
        worker.close()
    assert time.monotonic() - start < 10.0
    assert not worker.process.is_alive() and worker.process.exitcode == -signal.SIGKILL


def test_a_large_request_is_answered() -> None:
    worker = Worker("test worker", _nothing, _length, None)
    worker.submit(bytes(4 << 20))
    assert worker.collect(timeout_s=30.0).result == 4 << 20
    worker.close()


def test_write_outputs_draws_the_figures_itself_when_their_worker_hangs(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """A figure worker that never answers: one warning line, the figures drawn here
    (the same files), nothing left running."""
    import cutctl.report.plots
    from cutctl.execute import figure_worker, outputs
    from cutctl.report.plots import PLOT_FILES
    from tests.report.helpers import synthetic_log

    parent = os.getpid()
    original = cutctl.report.plots.plot_execution

    def hangs_in_the_child(*args: Any, **kwargs: Any) -> Any:
        if os.getpid() != parent:
            time.sleep(60.0)
        return original(*args, **kwargs)

    monkeypatch.setattr(cutctl.report.plots, "plot_execution", hangs_in_the_child)
    monkeypatch.setattr(cutctl.execute.worker, "ANSWER_TIMEOUT_S", 1.0)
    worker = figure_worker.FigureWorker()
    result = SimpleNamespace(log=synthetic_log(), report={"status": "ok"})
    written = outputs.write_outputs(result, tmp_path, figures=worker)  # type: ignore[arg-type]
    assert [p.name for p in written if p.name in PLOT_FILES] == list(PLOT_FILES)
    assert all((tmp_path / name).stat().st_size > 10_000 for name in PLOT_FILES)
    assert "figure worker did not answer" in capsys.readouterr().err
    assert not any(p.is_alive() for p in worker.processes)
