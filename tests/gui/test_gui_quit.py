"""Quitting without a window: Ctrl+Q / File > Quit quit at once when nothing would be lost and ask
first (the ``quit`` dialog) when part materials were edited or probes loaded; saving the scene
makes them saved; Esc (``close_dialog``) keeps the app."""

from __future__ import annotations

from fakes import FakeBackend, finish, write_probe

from relightviewer.gui.jobs import JobRunner
from relightviewer.gui.state import AppState


def _state():
    return AppState(FakeBackend(), runner=JobRunner())


def test_nothing_changed_quits_at_once():
    state = _state()
    assert state.unsaved_changes() == []
    assert state.ask_quit() is True
    assert state.quit_requested and state.dialog is None


def test_edited_material_asks_first_and_ctrl_q_again_quits():
    state = _state()
    state.materials.apply_preset(0, "polished metal (mirror)")
    changes = state.unsaved_changes()
    assert len(changes) == 1 and "edited materials" in changes[0] and "wall" in changes[0]
    assert state.ask_quit() is False
    assert not state.quit_requested
    assert state.dialog.kind == "quit" and state.dialog.fields["changes"] == changes
    state.close_dialog()  # Esc: back to the app
    assert not state.quit_requested and state.dialog is None
    state.ask_quit()
    assert state.ask_quit() is True  # Ctrl+Q twice
    assert state.quit_requested


def test_quit_button_submits_and_reset_material_is_not_a_change():
    state = _state()
    state.materials.apply_preset(0, "polished metal (mirror)")
    state.materials.reset_part_material(0)
    assert state.unsaved_changes() == []
    state.materials.apply_preset(1, "aluminium")
    state.ask_quit()
    assert state.submit_dialog() is True and state.quit_requested


def test_saving_keeps_the_materials_not_a_loaded_probe(tmp_path):
    """Save scene as writes the scene's parts and its own probes; a probe opened from a file is not
    part of it, so quitting would still lose it from the session."""
    state = _state()
    state.materials.apply_preset(2, "aluminium")
    state.open_probe(write_probe(tmp_path / "dusk.hdr"))
    finish(state)
    assert "dusk" in state.probes
    changes = state.unsaved_changes()
    assert len(changes) == 2 and changes[1] == "1 loaded probe (dusk)" and "rail" in changes[0]
    state.save_scene_as(tmp_path / "saved")
    finish(state)
    assert any("scene saved" in m.text for m in state.messages), [m.text for m in state.messages]
    assert state.unsaved_changes() == ["1 loaded probe (dusk)"]
    assert state.ask_quit() is False and state.dialog.kind == "quit"


def test_probe_from_the_command_line_is_not_unsaved(tmp_path):
    state = _state()
    state.startup_probes.add("sky")
    state.open_probe(write_probe(tmp_path / "sky.hdr"))
    finish(state)
    assert "sky" in state.probes and state.unsaved_changes() == []


def test_help_and_menu_say_ctrl_q_quits_and_esc_does_not():
    import subprocess
    import sys
    from pathlib import Path

    import relightviewer.gui.panels as panels

    out = subprocess.run([sys.executable, "-m", "relightviewer", "view", "--help"], capture_output=True, text=True,
                         timeout=60).stdout  # fmt: skip
    assert "Ctrl+Q" in out and "Esc never quits" in " ".join(out.split())
    source = Path(panels.__file__).read_text()
    assert 'menu_item("Quit", "Ctrl+Q"' in source and '"Esc"' not in source
