"""App-state logic without a window: sliders, switches, camera input, screenshots, dialogs, jobs."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from fakes import FakeBackend, finish, write_probe

from relightviewer.errors import InputError, OutputError
from relightviewer.gui.state import EXPOSURE_RANGE, GAMMA_RANGE, AppState
from relightviewer.render.camera import OrbitCamera
from relightviewer.render.settings import RenderSettings


@pytest.fixture
def state():
    return AppState(FakeBackend(), camera=OrbitCamera(azimuth=10.0, elevation=5.0, distance=20.0))


def test_defaults_pick_first_probe(state):
    assert state.settings.probe == "noon"
    assert state.probes == ["noon", "overcast"]


def test_exposure_and_gamma_clamped_and_counted(state):
    rev = state.revision
    state.set_exposure(3.5)
    assert state.settings.exposure == 3.5 and state.revision == rev + 1
    state.set_exposure(3.5)  # no change, no redraw
    assert state.revision == rev + 1
    state.set_exposure(1e9)
    assert state.settings.exposure == EXPOSURE_RANGE[1]
    state.set_gamma(0.0)
    assert state.settings.gamma == GAMMA_RANGE[0]
    with pytest.raises(InputError):
        state.set_exposure(float("nan"))
    assert state.settings.exposure == EXPOSURE_RANGE[1]


@pytest.mark.parametrize(
    "method,field,value",
    [
        ("set_tonemap", "tonemap", "aces"),
        ("set_shading", "shading", "thesis"),
        ("set_wall_mode", "wall_mode", "compare"),
        ("set_material", "material_override", "mirror"),
        ("set_material", "material_override", None),
    ],
)
def test_switches(state, method, field, value):
    getattr(state, method)(value)
    assert getattr(state.settings, field) == value
    state.settings.validate()


@pytest.mark.parametrize("method", ["set_tonemap", "set_shading", "set_wall_mode", "set_material"])
def test_switches_reject_unknown(state, method):
    before = state.settings.to_dict()
    with pytest.raises(InputError, match="must be one of"):
        getattr(state, method)("bogus")
    assert state.settings.to_dict() == before


def test_env_rotation_wraps(state):
    state.set_env_rotation(190.0)
    assert state.settings.env_yaw == pytest.approx(-170.0)
    state.set_env_rotation(-540.0)
    assert state.settings.env_yaw == pytest.approx(-180.0)


def test_probe_switch(state):
    finish_job = state.lighting.select_probe("overcast")  # a scene probe: loaded in the background
    assert finish_job is not None
    finish(state)
    assert state.settings.probe == "overcast" and state.backend.lighting.current == "overcast"
    with pytest.raises(InputError, match="no probe named"):
        state.lighting.select_probe("midnight")
    assert state.settings.probe == "overcast"


def test_left_drag_orbits_right_and_middle_pan(state):
    cam = state.camera
    az, el, target = cam.azimuth, cam.elevation, cam.target.copy()
    state.mouse_drag(50, 0)  # no button down: nothing
    assert cam.azimuth == az
    state.mouse_press("left")
    state.mouse_drag(40, -20)
    state.mouse_release("left")
    assert cam.azimuth != az and cam.elevation != el
    np.testing.assert_array_equal(cam.target, target)
    for button in ("right", "middle"):
        before = cam.target.copy()
        az = cam.azimuth
        state.mouse_press(button)
        state.mouse_drag(30, 10)
        state.mouse_release(button)
        assert cam.azimuth == az
        assert np.linalg.norm(cam.target - before) > 0


def test_scroll_zooms_and_reset(state):
    d = state.camera.distance
    state.scroll(2)
    assert state.camera.distance < d
    state.scroll(-4)
    assert state.camera.distance > d
    state.mouse_press("left")
    state.mouse_drag(100, 30)
    state.reset_camera()
    assert state.camera.distance == pytest.approx(d)
    assert state.camera.azimuth == pytest.approx(10.0)


def test_screenshot_request_rules(state, tmp_path):
    with pytest.raises(InputError, match=r"\.png"):
        state.screenshots.request(tmp_path / "shot.jpg")
    with pytest.raises(OutputError, match="does not exist"):
        state.screenshots.request(tmp_path / "missing" / "shot.png")
    req = state.screenshots.request(tmp_path / "shot.png", exr=True)
    assert req.exr == tmp_path / "shot.exr"
    assert state.screenshots.take_pending() is req
    assert state.screenshots.take_pending() is None


def test_screenshot_never_overwrites_an_input(tmp_path):
    probe = tmp_path / "sky.png"
    probe.write_bytes(b"x")
    st = AppState(FakeBackend(), inputs=[probe])
    assert st.screenshots.request(probe).png == tmp_path / "sky-2.png"  # numbered, the input untouched


def test_screenshot_written(state, tmp_path):
    from relightviewer.imageio import read_image

    ldr = np.zeros((4, 6, 3), np.uint8)
    ldr[1, 2] = (255, 128, 0)
    hdr = np.full((4, 6, 3), 7.5, np.float32)
    req = state.screenshots.request(tmp_path / "shot.png", exr=True)
    state.screenshots.take_pending()
    state.screenshots.save(req, ldr, hdr)
    finish(state)
    assert state.last_error is None
    assert read_image(tmp_path / "shot.png")[1, 2, 0] == pytest.approx(1.0)
    np.testing.assert_allclose(read_image(tmp_path / "shot.exr"), 7.5)
    assert "screenshot written" in state.messages[-1].text


def test_open_probe_job_adds_and_selects(state, tmp_path):
    state.open_probe(write_probe(tmp_path / "dusk.hdr"))
    finish(state)
    assert state.probes[-1] == "dusk"
    assert state.settings.probe == "dusk"
    assert state.last_error is None


def test_open_probe_bad_file_leaves_scene(state, tmp_path):
    bad = tmp_path / "bad.hdr"
    bad.write_bytes(b"garbage")
    rev = state.revision
    state.open_probe(bad)
    finish(state)
    assert state.probes == ["noon", "overcast"] and state.settings.probe == "noon"
    assert "not a Radiance HDR file" in state.last_error and "bad.hdr" in state.last_error
    assert state.revision == rev


def test_upload_failure_leaves_state(state, tmp_path):
    state.backend.fail_upload = True
    state.open_probe(write_probe(tmp_path / "dusk.hdr"))
    finish(state)
    assert state.settings.probe == "noon" and "dusk" not in state.probes
    assert state.last_error == "upload failed"


def test_missing_file_is_an_input_error(state, tmp_path):
    with pytest.raises(InputError, match="no such file"):
        state.open_probe(tmp_path / "nope.hdr")
    with pytest.raises(InputError, match="give the path"):
        state.open_model("  ")
    assert not state.jobs


def test_open_model_and_texture(state, tmp_path):
    model = tmp_path / "house.obj"
    model.write_text("v 0 0 0\n")
    tex = tmp_path / "bricks.png"
    tex.write_bytes(b"x")
    state.open_model(model)
    state.open_texture(tex, "reflectance")
    finish(state)
    assert state.backend.model == ("model", "house.obj")
    assert state.backend.walls["reflectance"] == ("texture", "bricks.png")
    assert state.settings.wall_mode == "reflectance"
    with pytest.raises(InputError, match="slot"):
        state.open_texture(tex, "albedo")


def test_cancel_job_leaves_scene(state, tmp_path):
    state.backend.gate = threading.Event()
    job = state.open_probe(write_probe(tmp_path / "dusk.hdr"))
    assert state.jobs == [job]
    job.cancel()
    finish(state)
    assert job.state == "cancelled"
    assert "dusk" not in state.probes and state.settings.probe == "noon"
    assert state.last_error is None and "cancelled" in state.messages[-1].text


def test_dialog_flow(state, tmp_path):
    state.open_dialog("open_probe")
    state.dialog.fields["path"] = str(tmp_path / "missing.hdr")
    assert state.submit_dialog() is False  # stays open, error shown in the dialog
    assert "no such file" in state.dialog.error
    state.dialog.fields["path"] = str(write_probe(tmp_path / "dawn.hdr"))
    assert state.submit_dialog() is True and state.dialog is None
    finish(state)
    assert state.settings.probe == "dawn"
    state.open_dialog("screenshot")
    state.dialog.fields.update(path=str(tmp_path / "a.png"), exr=True)
    assert state.submit_dialog()
    assert state.screenshots.path == str(tmp_path / "a.png") and state.screenshots.exr
    assert state.screenshots.pending.exr == tmp_path / "a.exr"


def test_readout_and_snapshot(state):
    state.set_readout((10.0, 20.0), np.array([1.0, 2.0, 3.0], np.float32))
    snap = state.snapshot()
    assert snap["readout"] == (1.0, 2.0, 3.0)
    assert snap["settings"]["probe"] == "noon"
    state.set_readout(None, None)
    assert state.readout is None


def test_initial_settings_validated():
    with pytest.raises(ValueError):
        AppState(FakeBackend(), settings=RenderSettings(gamma=-1.0))


def test_selecting_an_unprepared_probe_loads_it_in_the_background():
    state = AppState(FakeBackend())
    assert not state.backend.lighting.is_ready("overcast")  # a scene probe, read on first use
    state.backend.gate = threading.Event()
    job = state.lighting.select_probe("overcast")
    assert job is not None and state.settings.probe == "noon"  # still lit by the old one
    state.backend.gate.set()
    finish(state)
    assert state.settings.probe == "overcast" and state.last_error is None
    assert state.backend.lighting.current == "overcast"
    assert state.lighting.select_probe("noon") is None and state.settings.probe == "noon"  # ready: at once


def test_screenshot_button_numbers_instead_of_replacing(state, tmp_path):
    state.screenshots.path = str(tmp_path / "shot.png")
    assert state.screenshots.request().png == tmp_path / "shot.png"
    (tmp_path / "shot.png").write_bytes(b"x")
    assert state.screenshots.request().png == tmp_path / "shot-2.png"
    (tmp_path / "shot-2.exr").write_bytes(b"x")
    assert state.screenshots.request(exr=True).png == tmp_path / "shot-3.png"
    # an explicit path (the dialog, a script) is numbered too: an existing file is never replaced
    assert state.screenshots.request(tmp_path / "shot.png").png == tmp_path / "shot-2.png"


def test_state_jobs_tools_import_without_gl_or_imgui():
    import subprocess
    import sys

    heavy = ("moderngl", "imgui_bundle", "moderngl_window", "pyglet")
    code = (
        "import sys, relightviewer.gui.state, relightviewer.gui.jobs, relightviewer.gui.tools, "
        f"relightviewer.gui.display; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize(
    "window,environ,platform,ok",
    [
        ("pyglet", {}, "linux", False),
        ("glfw", {"DISPLAY": ""}, "linux", False),
        ("pyglet", {"DISPLAY": ":99"}, "linux", True),
        ("glfw", {"WAYLAND_DISPLAY": "wayland-0"}, "linux", True),
        ("headless", {}, "linux", True),
        ("pyglet", {}, "win32", True),
        ("pyglet", {}, "darwin", True),
    ],
)
def test_check_display(window, environ, platform, ok):
    from relightviewer.gui.display import check_display

    if ok:
        check_display(window, environ, platform)
    else:
        with pytest.raises(InputError, match="relightviewer render -o shot.png"):
            check_display(window, environ, platform)


def test_backends_implement_the_whole_protocol():
    """The SceneBackend protocol is complete and required: the GL backend and the test fake both
    have every member, and the GUI never probes its backend with getattr/hasattr."""
    import inspect
    import re
    from pathlib import Path

    from relightviewer.gui import state as state_module
    from relightviewer.gui.backend import RendererBackend
    from relightviewer.gui.state import SceneBackend

    methods = {n for n, v in vars(SceneBackend).items() if not n.startswith("_") and (callable(v) or
               isinstance(v, property))}  # fmt: skip
    attributes = set(SceneBackend.__annotations__)
    assert {"lighting", "revision"} <= attributes and {"render", "set_model", "scene_snapshot"} <= methods
    fake = FakeBackend()
    init_source = inspect.getsource(RendererBackend.__init__)
    for name in methods:
        assert callable(getattr(RendererBackend, name)) or isinstance(getattr(RendererBackend, name), property), name
        assert hasattr(fake, name), name
    for name in attributes:
        assert f"self.{name} =" in init_source and hasattr(fake, name), name
    gui = Path(state_module.__file__).parent
    probing = re.compile(r"(getattr|hasattr)\((self\.)?(app\.)?backend\b")
    offenders = [f"{p.name}:{i}" for p in gui.glob("*.py") for i, line in enumerate(p.read_text().splitlines(), 1)
                 if probing.search(line)]  # fmt: skip
    assert offenders == []
