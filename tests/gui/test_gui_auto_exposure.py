"""The app-state logic around auto exposure (when the request fires, what it sets, what cancels
it), without a window."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from fakes import FakeBackend

from relightviewer.errors import InputError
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


def test_meters_on_the_model_pixels_not_a_dark_background(state):
    """A bright model on a dark studio background: the exposure fits the model (key 0.18 on it),
    not the background's log-average, and the panel line says so."""
    frame = grey(0.001)  # the background
    mask = np.zeros(frame.shape[:2], bool)
    mask[10:30, 10:40] = True  # the model: 30 % of the view
    frame[mask] = 2.88
    state.request_auto_exposure()
    assert state.apply_auto_exposure(frame, mask) == pytest.approx(-4.0, abs=1e-5)
    assert "model (30 % of view)" in state.auto_exposure_info
    state.request_auto_exposure()
    whole = state.apply_auto_exposure(frame)  # no mask: the whole frame, far brighter exposure
    assert whole > 0 and "whole frame (no model)" in state.auto_exposure_info


def test_tiny_or_black_model_meters_on_the_whole_frame(state):
    frame = grey(0.72)
    mask = np.zeros(frame.shape[:2], bool)
    mask[0, 0] = True  # 0.05 % of the view
    frame[0, 0] = 100.0
    assert state.apply_auto_exposure(frame, mask) == pytest.approx(-2.0, abs=0.05)
    assert "model < 1 %" in state.auto_exposure_info
    mask[:10] = True
    frame[:10] = 0.0  # an unlit model
    assert state.apply_auto_exposure(frame, mask) == pytest.approx(-2.0, abs=0.05)
    assert "model black" in state.auto_exposure_info
    with pytest.raises(InputError, match="mask"):
        state.apply_auto_exposure(frame, mask[:5])
