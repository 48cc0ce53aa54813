"""save_scene → load_scene round trips: geometry, per-part materials, textures and probes come
back exactly; the shipped default scene and a scene's own folder are never written; a failed or
cancelled save leaves nothing behind."""

from __future__ import annotations

import json

import numpy as np
import pytest

from relightviewer.errors import CancelledError, OutputError
from relightviewer.imageio import read_image, write_image
from relightviewer.scene import Material, Part, ProbeSource, Scene, TextureSet, load_scene
from relightviewer.scene.saving import material_to_json, protected_folders, save_scene, write_obj


def _quad(name, x, material, **kw):
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    pos = np.array([[x, 0, 0], [x + 1, 0, 0], [x + 1, 1, 0], [x, 1, 0]], np.float32)
    pos += rng.normal(0, 1e-3, pos.shape).astype(np.float32)  # values with all float32 digits
    normals = np.tile(np.float32([0, 0, 1]), (4, 1))
    uvs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32) * np.float32(1 / 3)
    return Part(name, pos, normals, uvs, np.array([[0, 1, 2], [0, 2, 3]], np.uint32), material=material, **kw)


@pytest.fixture
def scene(tmp_path):
    rng = np.random.default_rng(1)
    src = tmp_path / "src"
    src.mkdir()
    sky = rng.uniform(0, 50, (8, 16, 3)).astype(np.float32)
    write_image(src / "sky.hdr", sky)
    wall = TextureSet(
        radiance=rng.uniform(0, 20, (6, 8, 3)).astype(np.float32),
        reflectance=rng.uniform(0, 1, (6, 8, 3)).astype(np.float32),
        texture=rng.uniform(0, 1, (4, 4, 3)).astype(np.float32),
    )
    parts = [
        _quad("wall", 0, Material("painted wood", "diffuse", albedo=(0.8, 0.5, 0.3)), texture_set="wall"),
        _quad("window", 1, Material("glass", "glass", ior=1.52, tint=(0.5, 0.6, 0.65)), texture_set="wall"),
        _quad("rail", 2, Material("metal", "glossy", albedo=(0, 0, 0), f0=(0.95, 0.64, 0.54), roughness=0.35)),
        _quad("sign", 3, Material("metal", "mirror", albedo=(0, 0, 0), f0=(0.9, 0.9, 0.9), roughness=0.0)),
        _quad("ground", 4, Material("painted wood", "diffuse", albedo=(0.8, 0.5, 0.3)),
              texture=rng.uniform(0, 1, (5, 5, 3)).astype(np.float32), focus=False),
    ]  # fmt: skip
    probes = [
        ProbeSource("noon", file=src / "sky.hdr", time=12.0, layout="latlong"),
        ProbeSource("dusk", image=rng.uniform(0, 2, (6, 4, 4, 3)).astype(np.float32), layout="cube", time=18.5),
    ]
    return Scene("test scene", parts, {"wall": wall}, probes, default_probe="noon", root=src)


def test_round_trip_gives_the_same_scene(scene, tmp_path):
    path = save_scene(scene, tmp_path / "copy")
    assert path == tmp_path / "copy" / "scene.json"
    back = load_scene(path)
    assert back.name == scene.name and back.units == scene.units
    assert [p.name for p in back.parts] == [p.name for p in scene.parts]
    for a, b in zip(scene.parts, back.parts, strict=True):
        for attr in ("positions", "normals", "uvs", "indices"):
            np.testing.assert_array_equal(getattr(b, attr), getattr(a, attr), err_msg=f"{a.name} {attr}")
        assert b.material == a.material or (b.material.name != a.material.name and
                                            material_to_json(b.material) == material_to_json(a.material))  # fmt: skip
        assert b.texture_set == a.texture_set and b.focus == a.focus
        if a.texture is not None:
            np.testing.assert_array_equal(b.texture, a.texture)
    for slot in ("radiance", "reflectance", "texture"):
        saved, original = back.texture_sets["wall"], scene.texture_sets["wall"]
        np.testing.assert_array_equal(getattr(saved, slot), getattr(original, slot))
    assert back.probe_names() == ["noon", "dusk"] and back.default_probe == "noon"
    from relightviewer.probe.convert import cube_from_layout

    noon, dusk = back.probes
    assert noon.time == 12.0 and noon.layout == "latlong"
    np.testing.assert_array_equal(noon.load()[0], scene.probes[0].load()[0])
    assert dusk.time == 18.5 and dusk.layout == "strip"  # the in-memory cube, as a strip file
    np.testing.assert_array_equal(cube_from_layout(dusk.load()[0], "strip"), scene.probes[1].image)
    # the probe file is copied byte for byte
    assert noon.file.read_bytes() == (tmp_path / "src" / "sky.hdr").read_bytes()


def test_materials_by_part_equal_ones_shared_names_unique(scene, tmp_path):
    save_scene(scene, tmp_path / "copy")
    doc = json.loads((tmp_path / "copy" / "scene.json").read_text())
    by_part = {p["name"]: p["material"] for p in doc["parts"]}
    assert by_part["wall"] == by_part["ground"]  # equal materials: one entry
    assert by_part["rail"] != by_part["sign"]  # two different materials both named "metal"
    assert len(doc["materials"]) == 4
    assert doc["materials"][by_part["window"]]["type"] == "glass"
    assert doc["materials"][by_part["window"]]["ior"] == pytest.approx(1.52)
    assert doc["materials"][by_part["rail"]]["roughness"] == pytest.approx(0.35)
    back = load_scene(tmp_path / "copy")
    types = {p.name: p.material.type for p in back.parts}
    assert types == {"wall": "diffuse", "window": "glass", "rail": "glossy", "sign": "mirror", "ground": "diffuse"}
    assert back.parts[2].material.f0 == pytest.approx((0.95, 0.64, 0.54))


def test_edited_material_survives_reload(scene, tmp_path):
    scene.parts[0].material = Material("wall", "glossy", albedo=(0.1, 0.1, 0.1), f0=(0.5, 0.5, 0.5), roughness=0.7)
    back = load_scene(save_scene(scene, tmp_path / "edited"))
    assert back.parts[0].material == scene.parts[0].material
    assert back.parts[4].material.type == "diffuse"


def test_one_shared_array_is_written_once(scene, tmp_path):
    image = np.full((4, 4, 3), 0.25, np.float32)
    scene.texture_sets["wall"].texture = image
    scene.parts[2].texture = image
    save_scene(scene, tmp_path / "copy")
    doc = json.loads((tmp_path / "copy" / "scene.json").read_text())
    rail = next(p for p in doc["parts"] if p["name"] == "rail")
    assert rail["texture"] == doc["texture_sets"]["wall"]["texture"]


def test_never_writes_the_default_scene_or_the_source_folder(scene, tmp_path):
    for folder in protected_folders():
        before = sorted((f.name, f.stat().st_mtime_ns) for f in folder.iterdir()) if folder.exists() else None
        with pytest.raises(OutputError, match="default scene"):
            save_scene(scene, folder, overwrite=True)
        after = sorted((f.name, f.stat().st_mtime_ns) for f in folder.iterdir()) if folder.exists() else None
        assert before == after
        with pytest.raises(OutputError, match="default scene"):
            save_scene(scene, folder / "mine")
    with pytest.raises(OutputError, match="loaded from this folder"):
        save_scene(scene, tmp_path / "src", overwrite=True)


def test_existing_folders(scene, tmp_path):
    save_scene(scene, tmp_path / "copy")
    with pytest.raises(OutputError, match="already saved"):
        save_scene(scene, tmp_path / "copy")
    scene.parts[0].material = Material("new", "mirror")
    save_scene(scene, tmp_path / "copy", overwrite=True)
    assert load_scene(tmp_path / "copy").parts[0].material.type == "mirror"
    other = tmp_path / "photos"
    other.mkdir()
    (other / "a.jpg").write_bytes(b"x")
    with pytest.raises(OutputError, match="other files"):
        save_scene(scene, other, overwrite=True)
    empty = tmp_path / "empty"
    empty.mkdir()
    save_scene(scene, empty)
    assert (empty / "scene.json").exists()
    with pytest.raises(OutputError, match="does not exist"):
        save_scene(scene, tmp_path / "no" / "such")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy", "empty", "photos", "src"]  # no temporaries


def test_cancel_leaves_nothing_and_keeps_the_old_copy(scene, tmp_path):
    save_scene(scene, tmp_path / "copy")
    before = (tmp_path / "copy" / "scene.json").read_text()
    seen = []

    def progress(fraction, message=""):
        seen.append(fraction)
        if fraction > 0.3:
            raise CancelledError("cancelled")

    scene.parts[0].material = Material("changed", "glass")
    with pytest.raises(CancelledError):
        save_scene(scene, tmp_path / "copy", overwrite=True, progress=progress)
    assert seen == sorted(seen) and seen[-1] > 0.3
    seen.clear()
    with pytest.raises(CancelledError):
        save_scene(scene, tmp_path / "fresh", progress=progress)
    assert (tmp_path / "copy" / "scene.json").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy", "src"]


def test_write_obj_round_trips_float32_through_trimesh(tmp_path):
    from relightviewer.scene.loading import _read_trimesh, _trimesh_parts

    part = _quad("x", 0.123456789, Material())
    write_obj(tmp_path / "x.obj", part)
    (back,) = _trimesh_parts(tmp_path / "x.obj", _read_trimesh(tmp_path / "x.obj"))
    np.testing.assert_array_equal(back.positions, part.positions)
    np.testing.assert_array_equal(back.uvs, part.uvs)
    np.testing.assert_array_equal(back.indices, part.indices)


def test_default_scene_copy_reloads_with_its_materials(tmp_path):
    from relightviewer.scene import default_scene

    scene = default_scene()
    scene.parts[1].material = Material("steel", "glossy", albedo=(0, 0, 0), f0=(0.6, 0.6, 0.6), roughness=0.2)
    back = load_scene(save_scene(scene, tmp_path / "mine"))
    assert [p.material for p in back.parts] == [p.material for p in scene.parts]
    assert back.default_probe == scene.default_probe
    np.testing.assert_array_equal(read_image(back.probe(back.default_probe).file),
                                  read_image(scene.probe(scene.default_probe).file))  # fmt: skip
