"""Settings remembered between sessions (gui/settings.py), the screenshot folder, the background
and environment controls of the panel."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
from fakes import FakeBackend

from relightviewer.errors import InputError, OutputError
from relightviewer.gui.app import ViewerOptions
from relightviewer.gui.file_dialogs import RecentFiles
from relightviewer.gui.jobs import JobRunner
from relightviewer.gui.settings import ENV_VAR, ViewerSettings, config_dir, set_render_value
from relightviewer.gui.state import AppState


@pytest.fixture
def config(tmp_path, monkeypatch):
    folder = tmp_path / "config"
    monkeypatch.setenv(ENV_VAR, str(folder))
    return folder


def _state(stored: ViewerSettings | None = None) -> AppState:
    state = AppState(FakeBackend(), runner=JobRunner(),
                     settings=None if stored is None else stored.render_settings(),
                     recent_path=stored)  # fmt: skip
    if stored is not None:
        stored.apply(state)
    return state


def test_config_dir_env_var_and_platform_default(config, monkeypatch):
    assert config_dir() == config
    assert ViewerSettings.default().path == config / "settings.json"
    monkeypatch.delenv(ENV_VAR)
    import platformdirs

    assert config_dir() == config_dir().parent / "relightviewer"
    assert str(config_dir()) == platformdirs.user_config_dir("relightviewer", appauthor=False)


def test_a_session_is_remembered_and_the_command_line_wins(config, tmp_path):
    stored = ViewerSettings.default()
    state = _state(stored)
    state.set_exposure(-2.5)
    state.set_gamma(1.8)
    state.set_tonemap("aces")
    set_render_value(state, "background_blur", 0.4)
    set_render_value(state, "env_strength", 3.0)
    state.screenshots.folder = str(tmp_path / "shots")
    stored.remember(state, (1000, 640))
    assert stored.save()
    assert sorted(p.name for p in config.iterdir()) == ["settings.json"]  # atomic: no temporary left
    again = ViewerSettings.default()
    s = again.render_settings()
    assert (s.exposure, s.gamma, s.tonemap, s.background_blur, s.env_strength) == (-2.5, 1.8, "aces", 0.4, 3.0)
    assert again.window_size() == (1000, 640)
    assert _state(again).screenshots.folder == str(tmp_path / "shots")
    s = again.render_settings(exposure=1.0, gamma=2.4)  # --exposure / --gamma
    assert (s.exposure, s.gamma, s.tonemap) == (1.0, 2.4, "aces")
    # the false-colour EV view (exposure diagnostics) is not a tone mapper to start in
    state.set_tonemap("ev")
    stored.remember(state)
    assert stored.get("tonemap") == "aces"
    state.set_tonemap("aces")
    # an exposure that auto exposure chose is metered again next time, not remembered
    state.apply_auto_exposure(np.full((8, 8, 3), 0.5, np.float32))
    assert state.auto_exposure_info
    stored.remember(state)
    assert stored.get("exposure") is None and stored.get("gamma") == 1.8


def test_a_damaged_file_is_one_warning_and_kept(config, capsys):
    config.mkdir()
    (config / "settings.json").write_text("{not json")
    stored = ViewerSettings.default()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "damaged" in err[0] and "settings.json" in err[0]
    assert stored.data == {} and stored.render_settings().gamma == 2.2
    stored.set("gamma", 2.0)
    assert stored.save()
    assert (config / "settings.json.corrupt").read_text() == "{not json"  # not lost
    assert json.loads((config / "settings.json").read_text()) == {"gamma": 2.0}


@pytest.mark.parametrize("content", ["[1, 2]", "\udcff", ""])
def test_other_unreadable_contents_start_from_defaults(config, capsys, content):
    config.mkdir()
    (config / "settings.json").write_bytes(content.encode("utf-8", "surrogateescape"))
    stored = ViewerSettings.default()
    assert stored.data == {}
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_folder_in_the_way_is_one_warning_never_a_crash(config, capsys):
    (config / "settings.json").mkdir(parents=True)
    stored = ViewerSettings.default()
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert stored.save() is False  # remembered for this session only
    assert (config / "settings.json").is_dir()


def test_unknown_keys_are_kept_and_bad_values_skipped(config, capsys):
    config.mkdir()
    (config / "settings.json").write_text(json.dumps({
        "from_a_newer_version": {"a": [1, 2]}, "gamma": -3, "tonemap": "sepia", "exposure": 1.5,
        "window_size": [10, 10], "recent_files": {"open_probe": ["/nowhere.hdr"]}}))  # fmt: skip
    stored = ViewerSettings.default()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(k in err[0] for k in ("gamma", "tonemap", "window_size"))
    assert stored.render_settings().exposure == 1.5 and stored.render_settings().gamma == 2.2
    assert stored.window_size() is None
    stored.remember(_state(stored))
    stored.save()
    data = json.loads((config / "settings.json").read_text())
    assert data["from_a_newer_version"] == {"a": [1, 2]}
    assert data["recent_files"] == {"open_probe": ["/nowhere.hdr"]}
    with pytest.raises(InputError):
        stored.set("gamma", "high")


def test_recent_files_live_in_the_settings_file(config, tmp_path):
    from relightviewer.imageio import write_image

    probe = tmp_path / "probes" / "dusk.hdr"
    probe.parent.mkdir()
    write_image(probe, np.full((8, 16, 3), 0.5, np.float32))
    stored = ViewerSettings.default()
    state = _state(stored)
    state.open_dialog("open_probe")
    state.dialog.fields["path"] = str(probe)
    assert state.submit_dialog()
    state.runner.wait_all(5)
    data = json.loads((config / "settings.json").read_text())  # saved when the list changed
    assert data["recent_files"]["open_probe"] == [str(probe.resolve())]
    again = ViewerSettings.default()
    assert RecentFiles(again).get("open_probe") == [str(probe.resolve())]
    stored.remember(state)
    assert stored.get("probe_folder") == str(probe.parent.resolve())
    assert stored.get("model_folder") is None
    # the native dialog starts in the last folder when the field is empty
    state.dialogs.native = True
    made = []

    class Pfd:
        def __init__(self, *args):
            made.append(args)

        def ready(self, _t=0):
            return False

        def kill(self):
            pass

    state.dialogs.browser_factory = Pfd
    state.open_dialog("open_probe")
    state.browse("path")
    assert made[0][1] == str(probe.parent.resolve())


def test_an_older_recent_json_is_taken_over(config, tmp_path):
    from relightviewer.imageio import write_image

    probe = tmp_path / "old.hdr"
    write_image(probe, np.full((8, 16, 3), 0.5, np.float32))
    config.mkdir()
    (config / "recent.json").write_text(json.dumps({"open_probe": [str(probe)]}))
    assert RecentFiles(ViewerSettings.default()).get("open_probe") == [str(probe)]


def test_viewer_options_remember_only_a_normal_session(config, tmp_path):
    assert ViewerOptions().remembered().path == config / "settings.json"
    assert ViewerOptions(settings=False).remembered().path is None  # view --no-settings
    assert ViewerOptions(script=tmp_path / "s.json").remembered().path is None
    assert ViewerOptions(snapshot=tmp_path / "s.png").remembered().path is None


def test_view_no_settings_is_an_option(config):
    import argparse

    from relightviewer.commands import view

    parser = argparse.ArgumentParser()
    view.add_arguments(parser)
    args = parser.parse_args(["--no-settings"])
    assert args.no_settings and args.gamma is None and args.size is None


def test_screenshots_go_to_the_folder_and_never_replace_a_file(tmp_path):
    state = _state()
    shots = tmp_path / "shots"
    state.screenshots.folder = str(shots)
    with pytest.raises(OutputError):
        state.screenshots.request()  # the folder does not exist: one message, nothing written
    shots.mkdir()
    assert state.screenshots.request().png == shots / "screenshot.png"
    (shots / "screenshot.png").write_bytes(b"x")
    assert state.screenshots.request().png == shots / "screenshot-2.png"
    assert state.screenshots.request("a.png").png == shots / "a.png"  # relative: into the folder
    assert state.screenshots.request(tmp_path / "b.png").png == tmp_path / "b.png"  # absolute: as given
    state.screenshots.folder = ""
    assert state.screenshots.target() == state.screenshots.target("screenshot.png")


def test_a_file_that_appears_before_the_write_is_not_replaced(tmp_path):
    from PIL import Image

    state = _state()
    state.screenshots.folder = str(tmp_path)
    req = state.screenshots.request()
    (tmp_path / "screenshot.png").write_bytes(b"someone else's")
    state.screenshots.save(req, np.zeros((4, 6, 4), np.uint8))  # RGBA: a see-through background
    state.runner.wait_all(5)
    state.poll()
    assert (tmp_path / "screenshot.png").read_bytes() == b"someone else's"
    with Image.open(tmp_path / "screenshot-2.png") as im:
        assert im.mode == "RGBA" and im.size == (6, 4)


def test_background_controls_clamp_and_redraw():
    state = _state()
    set_render_value(state, "background_strength", 100.0)
    assert state.settings.background_strength == 64.0
    set_render_value(state, "background_opacity", -1)
    assert state.settings.background_opacity == 0.0
    with pytest.raises(InputError):
        set_render_value(state, "background_opacity", float("nan"))
    with pytest.raises(InputError):
        set_render_value(state, "exposure", 1.0)
    state.settings.validate()


PANEL_SCRIPT = textwrap.dedent(
    r"""
    import json, sys
    sys.path.insert(0, sys.argv[1])
    from gl_script import egl_context, imgui_headless, panel_frames
    from fakes import FakeBackend
    from relightviewer.gui.state import AppState

    ctx = egl_context()
    W, H = 1024, 900
    fbo = ctx.simple_framebuffer((W, H))
    renderer, io = imgui_headless(ctx, W, H)
    state = AppState(FakeBackend())
    frame, click = panel_frames(fbo, renderer, io, state)
    frame(); frame()
    out = {"closed": "background_blur" in state.ui_rects}
    x0, y0, x1, y1 = state.ui_rects["background_header"]
    click(x0 + 20, (y0 + y1) / 2)  # open the section
    frame()
    names = ("background_strength", "background_blur", "background_opacity", "env_strength", "screenshot_folder")
    out["rects"] = {k: state.ui_rects.get(k) for k in names}
    for name in ("background_blur", "background_opacity"):
        x0, y0, x1, y1 = state.ui_rects[name]
        click(x0 + 0.75 * (x1 - x0), (y0 + y1) / 2)
        frame()
        out[name] = getattr(state.settings, name)
    renderer.shutdown()
    print(json.dumps(out))
    """
)


@pytest.mark.gl
@pytest.mark.slow  # a GL child process (3-5 s)
def test_panel_has_the_background_sliders_and_the_screenshot_folder():
    from gl_script import run_gl_script

    out = run_gl_script(PANEL_SCRIPT)
    assert not out["closed"]  # the section starts closed: the panel stays as short as before
    assert all(out["rects"].values()), out["rects"]
    assert 0.6 < out["background_blur"] < 0.9, out  # a click at 3/4 of the slider
    assert 0.6 < out["background_opacity"] < 0.9, out
