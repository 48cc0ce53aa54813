"""Per-part materials and "Save scene as" in the app state, without a window: a part's type,
presets and parameters are applied through the backend one part at a time, clamped to
energy-conserving ranges; saving writes a scene folder that reloads with the same materials."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fakes import FakeBackend, finish

from relightviewer.errors import FormatError, InputError
from relightviewer.gui.state import MATERIAL_PARAMS, MATERIAL_PRESETS, AppState
from relightviewer.scene import load_scene


@pytest.fixture
def state():
    return AppState(FakeBackend())


def materials(state):
    return [m for _, m in state.materials.parts()]


def test_parts_listed_in_draw_order(state):
    assert [n for n, _ in state.materials.parts()] == ["wall", "window", "rail"]
    assert [m.type for m in materials(state)] == ["diffuse", "glass", "diffuse"]
    assert not any(state.materials.part_edited(i) for i in range(3))


def test_parameter_changes_one_part_only(state):
    rev = state.revision
    state.materials.set_part_param(2, "albedo", (0.2, 0.4, 0.1))
    wall, window, rail = materials(state)
    assert rail.albedo == (0.2, 0.4, 0.1) and rail.type == "diffuse"
    assert wall.albedo == (0.9, 0.9, 0.9)  # shared the material before: not changed with it
    assert rail.name == "rail"  # an edited part gets its own material, named after it
    assert state.revision > rev and state.materials.part_edited(2) and not state.materials.part_edited(0)
    # the same value again is no upload
    uploads = state.backend.material_uploads
    state.materials.set_part_param(2, "albedo", (0.2, 0.4, 0.1))
    assert state.backend.material_uploads == uploads


def test_values_clamped_to_energy_conserving_ranges(state):
    state.materials.set_part_param(0, "albedo", (1.7, -0.5, 0.5))
    assert materials(state)[0].albedo == (1.0, 0.0, 0.5)
    state.materials.set_part_param(1, "ior", 9.0)
    assert materials(state)[1].ior == 3.0
    state.materials.set_part_param(1, "ior", 0.2)
    assert materials(state)[1].ior == 1.0
    state.materials.set_part_param(0, "albedo", 0.25)  # one number: grey
    assert materials(state)[0].albedo == (0.25, 0.25, 0.25)
    for bad in ((math.nan, 0, 0), (1, 2)):
        with pytest.raises(InputError):
            state.materials.set_part_param(0, "albedo", bad)
    with pytest.raises(InputError, match="unknown material parameter"):
        state.materials.set_part_param(0, "shininess", 3)
    with pytest.raises(InputError, match="no part 7"):
        state.materials.set_part_param(7, "albedo", 0.5)
    with pytest.raises(InputError, match="material type"):
        state.materials.set_part_type(0, "velvet")


def test_type_switch_uses_defaults_then_remembers(state):
    state.materials.set_part_type(0, "glossy")
    m = materials(state)[0]
    assert m.type == "glossy" and m.f0 == (0.9, 0.9, 0.9) and m.albedo == (0.0, 0.0, 0.0)  # metal defaults
    state.materials.set_part_param(0, "roughness", 0.8)
    state.materials.set_part_type(0, "diffuse")
    assert materials(state)[0].type == "diffuse"
    state.materials.set_part_type(0, "glossy")  # back: the part's own glossy parameters, not the defaults
    assert materials(state)[0].roughness == pytest.approx(0.8)
    for kind, params in MATERIAL_PARAMS.items():
        state.materials.set_part_type(1, kind)
        assert materials(state)[1].type == kind
        assert set(params) <= {"albedo", "f0", "tint", "ior", "roughness"}


def test_presets_set_type_and_parameters_and_show_part_materials(state):
    state.set_material("mirror")  # the global override hides per-part materials ...
    state.materials.apply_preset(2, "exposed metal (steel)")
    assert state.settings.material_override is None  # ... so a preset turns it off
    rail = materials(state)[2]
    assert rail.type == "glossy" and rail.f0 == (0.56, 0.57, 0.58) and rail.albedo == (0, 0, 0)
    state.materials.apply_preset(1, "window glass")
    assert materials(state)[1].type == "glass" and materials(state)[1].ior == pytest.approx(1.52)
    state.materials.apply_preset(0, "painted wood (green)")
    assert materials(state)[0].type == "diffuse" and materials(state)[0].albedo == (0.10, 0.30, 0.12)
    with pytest.raises(InputError, match="no material preset"):
        state.materials.apply_preset(0, "gold leaf")
    for kind, _ in MATERIAL_PRESETS.values():
        assert kind in MATERIAL_PARAMS


def test_reset_restores_the_material_the_scene_opened_with(state):
    before = materials(state)[1]
    state.materials.apply_preset(1, "polished metal (mirror)")
    assert state.materials.part_edited(1)
    state.materials.reset_part_material(1)
    assert materials(state)[1] == before and not state.materials.part_edited(1)


def test_failed_upload_leaves_the_part(state):
    before = materials(state)
    rev = state.revision
    state.backend.fail_upload = True
    with pytest.raises(FormatError):
        state.materials.set_part_param(0, "albedo", 0.1)
    assert materials(state) == before and state.revision == rev


def test_opening_a_model_resets_the_part_selection_and_originals(state, tmp_path):
    state.materials.select_part(2)
    state.materials.apply_preset(2, "aluminium")
    obj = tmp_path / "m.obj"
    obj.write_text("v 0 0 0\n")
    state.backend.scene.parts = state.backend.scene.parts[:1]  # the "new model" has one part
    state.open_model(obj)
    finish(state)
    state.poll()
    assert state.materials.selected_part == 0 and not state.materials.part_edited(0)


def test_backend_without_parts_has_no_material_controls():
    class Bare(FakeBackend):  # a scene with no parts, and nothing to save
        def part_materials(self):
            return []

        def scene_snapshot(self):
            return None

    state = AppState(Bare())
    assert state.materials.parts() == []
    with pytest.raises(InputError, match="no parts"):
        state.materials.set_part_param(0, "albedo", 0.5)
    with pytest.raises(InputError, match="no scene to save"):
        state.save_scene_as("somewhere")


# -- saving --------------------------------------------------------------------------------------


def test_save_scene_as_writes_what_is_shown(state, tmp_path):
    state.materials.apply_preset(0, "painted wood (green)")
    state.materials.apply_preset(1, "window glass")
    state.materials.apply_preset(2, "exposed metal (steel)")
    state.lighting.select_probe("overcast")
    finish(state)  # a scene probe read on first use
    job = state.save_scene_as(tmp_path / "mine")
    state.materials.set_part_param(2, "roughness", 1.0)  # an edit after "Save": not in the saved copy
    finish(state)
    state.poll()
    assert job.state == "done", job.error
    assert any("scene saved to" in m.text for m in state.messages)
    back = load_scene(tmp_path / "mine")
    saved = [p.material for p in back.parts]
    assert [m.type for m in saved] == ["diffuse", "glass", "glossy"]
    assert saved[0] == materials(state)[0] and saved[1] == materials(state)[1]
    assert saved[2].roughness == pytest.approx(0.35)  # as it was when saved
    assert back.default_probe == "overcast"  # the probe lighting the view
    np.testing.assert_array_equal(back.texture_sets["wall"].texture, state.backend.scene.texture_sets["wall"].texture)


def test_save_dialog_keeps_errors_in_the_dialog(state, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    dialog = state.open_dialog("save_scene")
    assert dialog.fields["path"] == str(tmp_path / "relightviewer-scene") and dialog.fields["overwrite"] is False
    assert state.submit_dialog()
    finish(state)
    state.poll()
    assert (tmp_path / "relightviewer-scene" / "scene.json").exists()
    # the next default is a new folder, not the one just written
    assert state.open_dialog("save_scene").fields["path"] == str(tmp_path / "relightviewer-scene-2")
    state.dialog.fields["path"] = str(tmp_path / "relightviewer-scene")
    assert not state.submit_dialog()
    assert "already saved" in state.dialog.error
    state.dialog.fields["overwrite"] = True
    state.materials.set_part_type(0, "mirror")
    assert state.submit_dialog()
    finish(state)
    state.poll()
    doc = json.loads((tmp_path / "relightviewer-scene" / "scene.json").read_text())
    wall = next(p for p in doc["parts"] if p["name"] == "wall")
    assert doc["materials"][wall["material"]]["type"] == "mirror"


def test_never_saves_over_the_shipped_default_scene(state):
    from relightviewer.scene.saving import protected_folders

    folders = protected_folders()
    if not folders:
        pytest.skip("no shipped default scene in this checkout")
    state.open_dialog("save_scene")
    state.dialog.fields.update(path=str(folders[0]), overwrite=True)
    assert not state.submit_dialog()
    assert "never overwritten" in state.dialog.error and not state.jobs
