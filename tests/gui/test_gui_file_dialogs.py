"""File choosing without a window: the native dialog (a fake pfd object) polled into the open
dialog's field, its absence refused with the reason, recent files kept per kind and between
sessions, a broken recent-files file ignored."""

from __future__ import annotations

import json

import pytest
from fakes import FakeBackend, write_probe

from relightviewer.errors import InputError
from relightviewer.gui.file_dialogs import NativeBrowser, RecentFiles, native_available
from relightviewer.gui.jobs import JobRunner
from relightviewer.gui.state import AppState


class FakePfd:
    """portable_file_dialogs' interface: ``ready(timeout)``, ``result()``, ``kill()``."""

    made: list = []

    def __init__(self, title, default, filters=None):
        self.args = (title, default, filters)
        self.answer = None
        self.killed = False
        FakePfd.made.append(self)

    def ready(self, timeout=20):
        return self.answer is not None

    def result(self):
        return self.answer

    def kill(self):
        self.killed = True


def _state(tmp_path=None):
    state = AppState(FakeBackend(), runner=JobRunner(), recent_path=None if tmp_path is None else tmp_path / "r.json")
    state.dialogs.browser_factory = FakePfd
    return state


def test_native_dialog_fills_the_field_when_it_answers(tmp_path):
    state = _state()
    state.dialogs.native = True
    state.open_dialog("open_probe")
    browser = state.browse("path")
    pfd = FakePfd.made[-1]
    assert "*.hdr" in pfd.args[2][1] and pfd.args[0] == "Open probe"
    state.poll()
    assert state.dialog.fields["path"] == "" and state.dialogs.browser is browser  # still open
    pfd.answer = [str(tmp_path / "sky.hdr")]
    state.poll()
    assert state.dialog.fields["path"] == str(tmp_path / "sky.hdr") and state.dialogs.browser is None


def test_cancelled_native_dialog_keeps_the_typed_path_and_closing_kills_it():
    state = _state()
    state.dialogs.native = True
    state.open_dialog("open_model")
    state.dialog.fields["path"] = "typed.obj"
    state.browse("path")
    FakePfd.made[-1].answer = []
    state.poll()
    assert state.dialog.fields["path"] == "typed.obj"
    state.browse("path")
    pfd = FakePfd.made[-1]
    state.close_dialog()  # Esc while the native dialog is up
    assert pfd.killed and state.dialogs.browser is None


def test_without_a_dialog_program_browse_says_type_the_path():
    state = _state()
    state.dialogs.native = False
    state.open_dialog("open_probe")
    with pytest.raises(InputError, match="type the path"):
        state.browse("path")
    assert not native_available("linux", which=lambda name: None)
    assert native_available("win32", which=lambda name: None)


def test_folder_mode_passes_no_filters():
    made = []

    def factory(*args):
        made.append(args)
        return FakePfd(*args)

    NativeBrowser("path", "Save scene as", "", "folder", ["x", "*"], factory=factory)
    assert len(made[0]) == 2


def test_recent_files_per_kind_between_sessions(tmp_path):
    state = _state(tmp_path)
    probe = write_probe(tmp_path / "dusk.hdr")
    state.open_dialog("open_probe")
    state.dialog.fields["path"] = str(probe)
    assert state.submit_dialog()
    state.runner.wait_all(5)
    assert state.dialogs.recent.get("open_probe") == [str(probe.resolve())]
    assert state.dialogs.recent.get("open_model") == []
    again = RecentFiles(tmp_path / "r.json")  # the next session
    assert again.get("open_probe") == [str(probe.resolve())]
    for k in range(12):
        again.add("open_probe", write_probe(tmp_path / f"p{k}.hdr"))
    assert len(again.get("open_probe")) == 8 and again.get("open_probe")[0].endswith("p11.hdr")
    (tmp_path / "p11.hdr").unlink()  # gone from disk: not offered
    assert not again.get("open_probe")[0].endswith("p11.hdr")


def test_failed_open_is_not_recent_and_a_broken_file_is_ignored(tmp_path):
    (tmp_path / "r.json").write_text("{not json")
    state = _state(tmp_path)
    state.open_dialog("open_probe")
    state.dialog.fields["path"] = str(tmp_path / "missing.hdr")
    assert not state.submit_dialog()
    assert state.dialogs.recent.get("open_probe") == []
    state.dialogs.recent.add("open_texture", write_probe(tmp_path / "t.hdr"))
    assert json.loads((tmp_path / "r.json").read_text())["open_texture"][0].endswith("t.hdr")
