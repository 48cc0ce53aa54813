"""The app-state logic around auto exposure (when the request fires, what it sets, what cancels
it), without a window."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from fakes import FakeBackend

from relightviewer.gui.jobs import JobRunner
from relightviewer.gui.state import EXPOSURE_RANGE, AppState


def grey(value, shape=(40, 50)):
    return np.full((*shape, 3), value, np.float32)


@pytest.fixture
def state():
    return AppState(FakeBackend(), runner=JobRunner())


def test_state_sets_the_exposure_once_from_the_frame(state):
    assert not state.auto_exposure_due()  # nothing asked
    state.request_auto_exposure()
    assert state.auto_exposure_due()
    rev = state.revision
    frame = grey(2.88)  # luminance 2.88 -> log2(0.18 / 2.88) = -4 stops
    assert state.apply_auto_exposure(frame) == pytest.approx(-4.0, abs=1e-5)
    assert state.settings.exposure == pytest.approx(-4.0, abs=1e-5) and state.revision == rev + 1
    assert not state.auto_exposure_pending and not state.auto_exposure_due()
    assert "0.18" in state.auto_exposure_info
    # far out of range: clamped to the slider
    state.request_auto_exposure()
    state.apply_auto_exposure(grey(1e-12))
    assert state.settings.exposure == EXPOSURE_RANGE[1]


def test_black_frame_leaves_the_exposure(state):
    state.set_exposure(1.5)
    state.request_auto_exposure()
    assert state.apply_auto_exposure(grey(0.0)) is None
    assert state.settings.exposure == 1.5 and not state.auto_exposure_pending
    assert "black" in state.messages[-1].text


def test_waits_for_the_load_it_follows_and_the_user_wins(state):
    gate = threading.Event()

    def work(progress):
        gate.wait(5)
        return "loaded"

    applied = []
    job = state.runner.submit("Open probe", work, on_done=lambda j: applied.append(j.result))
    state.request_auto_exposure(after=job)
    assert not state.auto_exposure_due()  # the probe is still loading
    gate.set()
    job.wait(5)
    assert not state.auto_exposure_due()  # finished, but not yet shown (not handed back)
    state.poll()
    assert applied == ["loaded"] and state.auto_exposure_due()
    state.set_exposure(-3.0)  # the user moved the slider first: the request is dropped
    assert not state.auto_exposure_due() and state.settings.exposure == -3.0
