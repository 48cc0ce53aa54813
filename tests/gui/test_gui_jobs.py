"""Background jobs: progress, cancel through the progress callback, errors, main-thread results."""

from __future__ import annotations

import threading

import pytest

from relightviewer.errors import InputError
from relightviewer.gui.jobs import JobRunner


def test_result_progress_and_on_done_on_main_thread():
    runner = JobRunner()
    seen = []
    main = threading.get_ident()

    def work(progress):
        progress(0.25, "quarter")
        assert threading.get_ident() != main
        return "ok"

    job = runner.submit("work", work, on_done=lambda j: seen.append((j.result, threading.get_ident())))
    assert job.wait(5)
    assert seen == []  # nothing applied until the main thread polls
    assert runner.poll() == [job]
    assert seen == [("ok", main)]
    assert job.state == "done" and job.snapshot() == (1.0, "done")
    assert runner.poll() == [] and runner.active == []


def test_progress_clamped_and_visible_while_running():
    runner = JobRunner()
    go = threading.Event()
    reported = threading.Event()

    def work(progress):
        progress(7.0, "too far")
        reported.set()
        go.wait(5)
        return 1

    job = runner.submit("clamp", work)
    assert reported.wait(5)
    assert job.snapshot() == (1.0, "too far")
    assert runner.active == [job] and job.running
    go.set()
    assert runner.wait_all(5)


def test_cancel_raises_at_next_progress_report():
    runner = JobRunner()
    started = threading.Event()
    steps = []

    def work(progress):
        started.set()
        for i in range(10_000):
            progress(i / 10_000, f"step {i}")
            steps.append(i)
            threading.Event().wait(0.001)
        return "finished"

    job = runner.submit("long", work)
    assert started.wait(5)
    job.cancel()
    assert job.wait(5)
    assert job.state == "cancelled" and job.result is None
    assert len(steps) < 10_000
    assert "cancelled" in job.error


def test_cancel_after_last_report_still_cancels():
    runner = JobRunner()
    gate = threading.Event()

    def work(progress):
        gate.wait(5)  # never reports again
        return 1

    job = runner.submit("quiet", work)
    job.cancel()
    gate.set()
    assert job.wait(5)
    assert job.state == "cancelled"


def test_user_error_and_bug_are_failures():
    runner = JobRunner()

    def user(progress):
        raise InputError("photo.png: no such file")

    def bug(progress):
        return 1 / 0

    a = runner.submit("user", user)
    b = runner.submit("bug", bug)
    assert runner.wait_all(5)
    assert a.state == "failed" and a.error == "photo.png: no such file" and a.traceback is None
    assert b.state == "failed" and b.error.startswith("ZeroDivisionError") and "Traceback" in b.traceback


@pytest.mark.parametrize("n", [3])
def test_several_jobs_at_once(n):
    runner = JobRunner()
    jobs = [runner.submit(f"j{i}", lambda progress, i=i: i * i) for i in range(n)]
    assert runner.wait_all(5)
    assert sorted(j.result for j in runner.poll()) == [0, 1, 4]
    assert all(j.elapsed >= 0 for j in jobs)


def test_after_orders_results_not_work():
    runner = JobRunner()
    gate = threading.Event()
    applied = []

    def slow(progress):
        gate.wait(5)
        return "model"

    first = runner.submit("model", slow, on_done=lambda j: applied.append(j.result))
    second = runner.submit("texture", lambda progress: "texture", on_done=lambda j: applied.append(j.result),
                           after=first)  # fmt: skip
    assert second.wait(5)  # the second job's work is done at once ...
    assert runner.poll() == [] and applied == []  # ... but its result waits for the first
    gate.set()
    assert runner.wait_all(5)
    assert [j.name for j in runner.poll()] == ["model", "texture"]
    assert applied == ["model", "texture"]
