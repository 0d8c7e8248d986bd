"""The project's one worker pool (imaging._pool): a dead worker fails only its own task,
a stopped pool hands over what had arrived, and the sweep's rows say why a case failed."""

from __future__ import annotations

import os
import signal
import time

import pytest

from imaging._pool import MAX_JOBS, WorkerDied, run_in_pool


def _square_or_die(i: int, die: int) -> int:
    """Top-level (spawn pickles it by name): SIGKILL this worker on task ``die``."""
    if i == die:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.2)   # in flight beside the one that dies (the order of events is not assumed)
    return i * i


def _fail_on(i: int, bad: int) -> int:
    if i == bad:
        raise ArithmeticError(f"task {i} is bad")
    return i + 100


def test_a_sigkilled_worker_fails_only_its_task():
    results, errors = {}, {}
    run_in_pool(_square_or_die, [(i, 3) for i in range(8)], jobs=2,
                on_result=results.__setitem__, on_error=errors.__setitem__, opencv=False)
    assert set(errors) == {3}
    assert isinstance(errors[3], WorkerDied)
    assert "SIGKILL" in str(errors[3]) and "this task" in str(errors[3])
    assert results == {i: i * i for i in range(8) if i != 3}


def test_a_task_exception_is_its_own_row_with_on_error():
    results, errors = {}, {}
    run_in_pool(_fail_on, [(i, 2) for i in range(5)], jobs=2, on_result=results.__setitem__,
                on_error=errors.__setitem__, opencv=False)
    assert list(errors) == [2] and isinstance(errors[2], ArithmeticError)
    assert results == {i: i + 100 for i in (0, 1, 3, 4)}


def test_without_on_error_a_task_exception_is_raised():
    with pytest.raises(ArithmeticError, match="task 1 is bad"):
        run_in_pool(_fail_on, [(i, 1) for i in range(3)], jobs=2,
                    on_result=lambda i, r: None, opencv=False)


@pytest.mark.parametrize("jobs", [0, -1, MAX_JOBS + 1, 10**22, "many"])
def test_jobs_out_of_range_is_a_value_error(jobs):
    with pytest.raises(ValueError, match="jobs must be"):
        run_in_pool(_fail_on, [(0, 1)], jobs=jobs, on_result=lambda i, r: None)


def test_a_dead_workers_sweep_row_says_why():
    from sheetlab.sweep import SweepCase, _error_record

    rec = _error_record(SweepCase(ev=47.0), WorkerDied(
        "its worker process was killed by SIGKILL while running this task"))
    assert rec["status"].startswith("error: WorkerDied: its worker process was killed by SIGKILL")
    assert rec["regime"] == "failed"
