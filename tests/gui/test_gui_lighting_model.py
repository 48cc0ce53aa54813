"""The panel's "light:" line: what lit the last frame and what SH would have cost (issue 12)."""

from __future__ import annotations

import numpy as np
from fakes import FakeBackend, finish, settle

from relightviewer.gui.state import AppState
from relightviewer.imageio import write_image
from relightviewer.render.camera import OrbitCamera


def _frame(state: AppState):
    """A frame, then the sun look-up it asked for (a worker), then the frame with its result."""
    state.backend.render(state.camera, state.settings, 8, 8, None)
    state.poll()
    settle(state)
    return state.backend.render(state.camera, state.settings, 8, 8, None)


def test_the_line_follows_the_probe_it_describes(tmp_path):
    state = AppState(FakeBackend(), camera=OrbitCamera(azimuth=10.0, elevation=5.0, distance=20.0))
    assert state.lighting.model_lines() == ("", "")  # nothing drawn yet: nothing claimed
    grey = tmp_path / "grey.exr"
    write_image(grey, np.full((16, 32, 3), 0.5, np.float32))
    studio = tmp_path / "studio.exr"  # one softbox on a dark studio: SH9 cannot hold it
    img = np.full((16, 32, 3), 0.05, np.float32)
    img[3:6, 8:13] = 20.0
    write_image(studio, img)
    state.open_probe(grey)
    finish(state)
    _frame(state)
    short, full = state.lighting.model_lines()
    assert short == "SH9, 0.0 % off exact" and "no sun" in full
    state.open_probe(studio)
    finish(state)
    frame = _frame(state)
    short, full = state.lighting.model_lines()
    assert frame.diffuse_model == "cube" and short.startswith("exact irradiance cube (SH9 ")
    assert f"{100 * frame.sh_error:.1f} % off" in short and "exact irradiance cube 32²" in full


def test_occlusion_is_computed_in_a_worker_once_per_scene(tmp_path):
    backend = FakeBackend()
    state = AppState(backend, camera=OrbitCamera(azimuth=10.0, elevation=5.0, distance=20.0))
    state.lighting.refine_occlusion = 0  # the coarse job alone (the refined one: test_gui_occlusion.py)
    state.poll()
    settle(state)
    assert backend.occlusions_prepared == 1 and backend.occlusion is not None
    assert set(backend.occlusion.parts) == {p.name for p in backend.scene.parts}
    grey = tmp_path / "grey.exr"
    write_image(grey, np.full((16, 32, 3), 0.5, np.float32))
    state.open_probe(grey)  # new light, same meshes: nothing recomputed
    settle(state)
    state.set_env_rotation(40.0)
    settle(state)
    assert backend.occlusions_prepared == 1
    state.settings.occlusion = False  # off: a new scene asks for none
    backend._scene = backend.scene.__class__("other", list(backend.scene.parts))
    state.poll()
    settle(state)
    assert backend.occlusions_prepared == 1


def test_a_large_probe_is_lit_by_a_stand_in_until_it_is_ready(tmp_path):
    import threading
    import time

    backend = FakeBackend()
    state = AppState(backend, camera=OrbitCamera(azimuth=10.0, elevation=5.0, distance=20.0))
    big = tmp_path / "big.exr"
    img = np.full((256, 512, 3), 0.5, np.float32)
    img[:40] = 2.0  # a bright band: the stand-in must carry the same power
    write_image(big, img)
    release = threading.Event()
    full_prepare = backend.lighting.prepare_probe

    def held(*args, **kwargs):  # the full preparation waits until the stand-in was checked
        assert release.wait(20)
        return full_prepare(*args, **kwargs)

    backend.lighting.prepare_probe = held
    state.open_probe(big)
    deadline = time.monotonic() + 20
    while state.lighting._previews.empty() and time.monotonic() < deadline:
        time.sleep(0.01)
    state.poll()
    assert state.settings.probe == "big"
    stand_in = backend.lighting.resolve()
    assert stand_in.environment.size == 64
    release.set()
    finish(state)
    full = backend.lighting.resolve()
    assert full.environment.size == 128 and full.environment.key != stand_in.environment.key
    # the stand-in's diffuse light is the full probe's (power kept by the area-weighted reduction)
    np.testing.assert_allclose(stand_in.irradiance_sh[0], full.irradiance_sh[0], rtol=2e-3)


def test_no_stand_in_when_the_full_probe_is_applied_first(tmp_path):
    backend = FakeBackend()
    state = AppState(backend, camera=OrbitCamera(azimuth=10.0, elevation=5.0, distance=20.0))
    big = tmp_path / "big.exr"
    write_image(big, np.full((256, 512, 3), 0.5, np.float32))
    state.open_probe(big)
    finish(state)  # the job's result applied before the lighting poll drains the stand-in
    assert backend.lighting.resolve().environment.size == 128
    state.poll()
    assert backend.lighting.resolve().environment.size == 128
