"""Progressive occlusion in the viewer: the coarse occlusion first, then the refined one (issue 12)."""

from __future__ import annotations

import threading

import pytest
from fakes import FakeBackend, finish, settle

from relightviewer.gui.state import AppState
from relightviewer.lighting.occlusion import REFINE_LEVELS, OpenShares
from relightviewer.render.camera import OrbitCamera


class _GatedRefinement(FakeBackend):
    """The refined occlusion waits for ``release`` (the coarse one does not)."""

    def __init__(self) -> None:
        super().__init__()
        self.release = threading.Event()
        self.started = threading.Event()

    def prepare_occlusion(self, scene, progress, levels=0):
        if levels:
            progress(0.0, "refining")
            self.started.set()
            assert self.release.wait(10.0)
        return super().prepare_occlusion(scene, progress, levels)


def _state(backend) -> AppState:
    assert REFINE_LEVELS  # the suite's conftest turns the refinement off by default: these tests ask for it
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RELIGHTVIEWER_OCCLUSION_LEVELS", str(REFINE_LEVELS))
        return _new_state(backend)


def _new_state(backend) -> AppState:
    return AppState(backend, camera=OrbitCamera(azimuth=10.0, elevation=5.0, distance=20.0))


def test_the_coarse_occlusion_is_drawn_first_then_the_refined_one_with_its_tables_swapped_in():
    backend = _GatedRefinement()
    state = _state(backend)
    state.poll()
    finish(state)  # the coarse job: applied, and it starts the refined one
    assert backend.occlusion is not None and backend.occlusion.levels == 0
    assert backend.started.wait(5.0) and backend.occlusion_levels == [0]
    (job,) = state.runner.active  # shown with its progress like the first one
    assert job.name.startswith("Refining the occlusion") and job.message == "refining"
    state.poll()
    assert backend.occlusion.levels == 0  # still the coarse one while it runs
    backend.release.set()
    settle(state)
    assert backend.occlusion_levels == [0, REFINE_LEVELS]
    occ = backend.occlusion
    assert occ.levels == REFINE_LEVELS and set(occ.shares) == set(occ.parts) == {p.name for p in backend.scene.parts}
    assert all(isinstance(s, OpenShares) and s.tree.fine == len(s.tree.root) for s in occ.shares.values())
    state.poll()
    settle(state)
    assert backend.occlusions_prepared == 2  # nothing more for the same scene


def test_a_scene_opened_while_refining_gets_its_own_occlusion_and_the_old_one_is_not_refined_again():
    backend = _GatedRefinement()
    state = _state(backend)
    state.poll()
    finish(state)
    backend._scene = backend.scene.__class__("other", list(backend.scene.parts)[:1])
    assert backend.started.wait(5.0)
    state.poll()  # the refined job still runs: nothing new yet
    assert backend.occlusion_levels == [0] and len(state.runner.active) == 1
    backend.release.set()
    settle(state)
    state.poll()
    settle(state)
    # the new scene: coarse, then refined; the first scene's refinement was the only other
    assert backend.occlusion_levels == [0, REFINE_LEVELS, 0, REFINE_LEVELS]
    assert set(backend.occlusion.parts) == {p.name for p in backend.scene.parts}


def test_refinement_off_runs_the_coarse_job_alone(monkeypatch):
    backend = FakeBackend()
    state = _state(backend)
    state.lighting.refine_occlusion = 0
    monkeypatch.setenv("RELIGHTVIEWER_OCCLUSION_LEVELS", "0")  # the environment variable does the same
    assert _new_state(FakeBackend()).lighting.refine_occlusion == 0
    state.poll()
    settle(state)
    assert backend.occlusion_levels == [0] and backend.occlusion.levels == 0 and not backend.occlusion.shares
