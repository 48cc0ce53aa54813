"""Scene loading: scene.json folders, users' models through trimesh, placement, the fallback."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from relightviewer.errors import FormatError, InputError
from relightviewer.imageio import write_image
from relightviewer.scene import (
    Material,
    Part,
    Scene,
    default_scene,
    default_scene_path,
    load_model,
    load_scene,
    place_parts,
)
from relightviewer.scene.loading import DEFAULT_MODEL_SIZE, srgb_to_linear
from relightviewer.scene.procedural import procedural_scene, procedural_sky


def _check_placed(scene: Scene, size=DEFAULT_MODEL_SIZE):
    lo, hi = scene.bounds()
    assert lo[1] == pytest.approx(0.0, abs=1e-5)
    assert (lo[0] + hi[0]) / 2 == pytest.approx(0.0, abs=1e-4)
    assert (lo[2] + hi[2]) / 2 == pytest.approx(0.0, abs=1e-4)
    assert (hi - lo).max() == pytest.approx(size, rel=1e-5)
    for p in scene.parts:
        np.testing.assert_allclose(np.linalg.norm(p.normals, axis=1), 1.0, atol=1e-4)


def test_family_house_obj(shared_data):
    folder = shared_data / "models" / "family-houses"
    scene = load_model(folder / "house1_baked.obj", texture=folder / "house_a_bake.png")
    _check_placed(scene)
    part = scene.parts[0]
    assert part.texture.shape == (1024, 1024, 3) and part.texture.dtype == np.float32
    assert 0.0 <= part.texture.min() and part.texture.max() <= 1.0
    # decoded from sRGB: darker than the raw codes / 255
    raw = np.asarray(Image.open(folder / "house_a_bake.png").convert("RGB"), np.float64) / 255
    assert part.texture.mean() < raw.mean()
    np.testing.assert_allclose(part.texture, srgb_to_linear(raw), atol=1e-6)
    assert part.uvs.min() >= -0.01 and part.uvs.max() <= 1.01 and part.uvs.std() > 0.1
    assert scene.material_types() == {"diffuse"}


@pytest.mark.parametrize("name", ["house1_baked.obj", "house3_baked.obj"])
def test_family_houses_keep_their_shape(shared_data, name):
    path = shared_data / "models" / "family-houses" / name
    raw = trimesh.load(path, process=False)
    scene = load_model(path, size=None)
    ext = raw.bounds[1] - raw.bounds[0]
    lo, hi = scene.bounds()
    np.testing.assert_allclose(hi - lo, ext, rtol=1e-5)
    assert sum(len(p.indices) for p in scene.parts) == len(raw.faces)


def _textured_box_glb(path):
    box = trimesh.creation.box(extents=(2.0, 1.0, 4.0))
    uv = (box.vertices[:, [0, 2]] - box.vertices[:, [0, 2]].min(0)) / np.ptp(box.vertices[:, [0, 2]], axis=0)
    img = Image.fromarray(np.tile(np.array([[[200, 30, 30]], [[30, 30, 200]]], np.uint8), (8, 16, 1)))
    material = trimesh.visual.material.PBRMaterial(baseColorTexture=img)
    box.visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    box.apply_translation((5.0, 3.0, -2.0))
    box.export(path)
    return uv


def test_generated_glb_with_texture(tmp_path):
    path = tmp_path / "box.glb"
    uv = _textured_box_glb(path)
    scene = load_model(path, size=8.0)
    _check_placed(scene, size=8.0)
    part = scene.parts[0]
    assert part.texture is not None and part.texture.shape == (16, 16, 3)
    # red rows and blue rows, decoded to linear
    assert part.texture[..., 0].max() == pytest.approx(float(srgb_to_linear(200 / 255)), abs=1e-3)
    # UVs survive the glTF round trip (as a set: glTF may reorder vertices)
    assert {tuple(np.round(u, 4)) for u in part.uvs} == {tuple(np.round(u, 4)) for u in uv}
    lo, hi = scene.bounds()
    np.testing.assert_allclose(hi - lo, [4.0, 2.0, 8.0], rtol=1e-5)  # scaled 2x, shape kept


def test_an_array_texture_is_checked_once_by_the_array_policy(tmp_path):
    path = tmp_path / "box.glb"
    _textured_box_glb(path)
    rgba = np.full((4, 4, 4), 0.5, np.float16)
    scene = load_model(path, texture=rgba)
    tex = scene.parts[0].texture
    assert tex.shape == (4, 4, 3) and tex.dtype == np.float32  # alpha dropped, float16 promoted
    rgba[1, 1, 0] = np.nan
    with pytest.raises(InputError, match=r"texture: 1 non-finite value \(NaN or inf\)"):
        load_model(path, texture=rgba)


def test_generated_ply_and_z_up(tmp_path):
    path = tmp_path / "cyl.ply"
    cyl = trimesh.creation.cylinder(radius=1.0, height=6.0)  # along +Z
    cyl.export(path)
    y_up = load_model(path, size=None)
    lo, hi = y_up.bounds()
    assert hi[2] - lo[2] == pytest.approx(6.0, rel=1e-5)
    z_up = load_model(path, size=None, up="z")
    lo, hi = z_up.bounds()
    assert hi[1] - lo[1] == pytest.approx(6.0, rel=1e-5)  # now standing up
    np.testing.assert_allclose(np.abs(z_up.parts[0].normals).max(axis=0)[1], 1.0, atol=1e-3)


def test_model_material_override(tmp_path):
    path = tmp_path / "s.ply"
    trimesh.creation.icosphere(subdivisions=1).export(path)
    scene = load_model(path, material="glass")
    assert scene.material_types() == {"glass"}


def test_model_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="nothing.obj"):
        load_model(tmp_path / "nothing.obj")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(InputError, match="notes.txt"):
        load_model(tmp_path / "notes.txt")
    (tmp_path / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(FormatError, match="broken.glb"):
        load_model(tmp_path / "broken.glb")


def test_place_parts():
    p = Part("p", [[1, 2, 3], [3, 6, 4], [2, 2, 7]], [[0, 1, 0]] * 3, [[0, 0]] * 3, [[0, 1, 2]])
    scale = place_parts([p], size=2.0)
    assert scale == pytest.approx(0.5)
    np.testing.assert_allclose(p.positions.min(0), [-0.5, 0.0, -1.0])
    np.testing.assert_allclose(p.positions.max(0), [0.5, 2.0, 1.0])


def _write_scene(root, doc):
    root.mkdir(exist_ok=True)
    walls = trimesh.creation.box(extents=(4.0, 3.0, 2.0))
    walls.apply_translation((0, 1.5, 0))
    walls.visual = trimesh.visual.TextureVisuals(uv=np.random.default_rng(0).random((len(walls.vertices), 2)))
    walls.export(root / "walls.obj", include_normals=True)
    write_image(root / "wall_radiance.hdr", np.full((4, 4, 3), 300.0, np.float32))
    write_image(root / "wall_reflectance.exr", np.full((4, 4, 3), 0.4, np.float32))
    write_image(root / "wall_texture.png", np.full((4, 4, 3), 0.5, np.float32))
    write_image(root / "sky.hdr", procedural_sky(16))
    (root / "scene.json").write_text(json.dumps(doc))
    return root


GOOD = {
    "version": 1,
    "name": "test scene",
    "parts": [
        {"name": "walls", "mesh": "walls.obj", "texture_set": "wall", "material": "painted"},
        {"name": "windows", "mesh": "walls.obj", "material": "glass"},
    ],
    "texture_sets": {"wall": {"radiance": "wall_radiance.hdr", "reflectance": "wall_reflectance.exr",
                              "texture": "wall_texture.png"}},
    "materials": {"painted": {"type": "diffuse", "albedo": [0.9, 0.9, 0.9]},
                  "glass": {"type": "glass", "ior": 1.45}},
    "probes": [{"name": "noon", "file": "sky.hdr", "time": 12.0}],
    "default_probe": "noon",
}


def test_load_scene_folder(tmp_path):
    root = _write_scene(tmp_path / "s", GOOD)
    for target in (root, root / "scene.json"):
        scene = load_scene(target)
        assert scene.name == "test scene"
        assert [p.name for p in scene.parts] == ["walls", "windows"]
        assert scene.parts[0].material == Material("painted", "diffuse", albedo=(0.9, 0.9, 0.9))
        assert scene.parts[1].material.ior == 1.45 and scene.parts[1].material.type == "glass"
        assert scene.parts[0].texture_set == "wall"
        ts = scene.texture_sets["wall"]
        assert ts.radiance.max() == pytest.approx(300.0, rel=1e-2)  # linear HDR, untouched
        np.testing.assert_allclose(ts.reflectance, 0.4, rtol=1e-6)
        np.testing.assert_allclose(ts.texture, srgb_to_linear(np.round(0.5 * 255) / 255), atol=1e-6)  # sRGB decoded
        probe = scene.probe("noon")
        assert probe.time == 12.0 and probe.image is None  # lazy
        image, _ = probe.load()
        assert image.shape == (16, 32, 3)
        assert scene.default_probe == "noon"
        lo, hi = scene.bounds()
        np.testing.assert_allclose(hi - lo, [4.0, 3.0, 2.0], rtol=1e-5)  # metres kept


@pytest.mark.parametrize(
    "change, error, match",
    [
        (lambda d: d.update(version=2), FormatError, "version"),
        (lambda d: d["parts"][0].update(mesh="gone.obj"), InputError, "gone.obj"),
        (lambda d: d["parts"][0].update(material="chrome"), FormatError, "chrome"),
        (lambda d: d["parts"][0].update(texture_set="brick"), FormatError, "brick"),
        (lambda d: d["materials"]["glass"].update(type="plasma"), FormatError, "plasma"),
        (lambda d: d["materials"]["painted"].update(albedo=[1, 2]), FormatError, "albedo"),
        (lambda d: d.update(default_probe="dusk"), FormatError, "dusk"),
        (lambda d: d.update(parts=[]), FormatError, "parts"),
        (lambda d: d["texture_sets"]["wall"].update(normal="n.png"), FormatError, "normal"),
    ],
)
def test_scene_errors(tmp_path, change, error, match):
    doc = json.loads(json.dumps(GOOD))
    change(doc)
    root = _write_scene(tmp_path / "s", doc)
    with pytest.raises(error, match=match) as info:
        load_scene(root)
    assert "scene.json" in str(info.value)


def test_scene_bad_json(tmp_path):
    (tmp_path / "scene.json").write_text("{ not json")
    with pytest.raises(FormatError, match="scene.json.*not valid JSON"):
        load_scene(tmp_path)
    with pytest.raises(InputError, match="no such scene"):
        load_scene(tmp_path / "elsewhere")


def test_default_scene_fallback_only_without_assets():
    scene = default_scene()
    if default_scene_path() is None:
        assert scene.procedural
    else:
        assert not scene.procedural and scene.parts


def test_procedural_scene():
    scene = procedural_scene()
    assert scene.material_types() == {"diffuse", "glass"}
    assert scene.probe_names() == ["noon", "afternoon", "overcast"]
    lo, hi = scene.bounds(focus_only=True)
    assert lo[1] == 0.0 and hi[1] == pytest.approx(7.0)
    ts = scene.texture_sets["wall"]
    assert ts.reflectance.max() <= 1.0 and ts.radiance.max() > 10.0 and ts.texture.max() <= 1.0
    sky, _ = scene.probe("noon").load()
    assert sky.max() > 65504.0  # a sun float16 cannot hold
    walls = scene.parts[0]
    assert walls.texture_set == "wall" and walls.uvs[:, 0].min() == 0.0 and walls.uvs[:, 0].max() == 1.0


def test_part_and_material_validation():
    with pytest.raises(ValueError, match="normals"):
        Part("p", np.zeros((3, 3)), np.zeros((2, 3)), np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="out of range"):
        Part("p", np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 2)), [[0, 1, 3]])
    with pytest.raises(ValueError, match="type"):
        Material("m", "velvet")
    with pytest.raises(ValueError, match="roughness"):
        Material("m", "glossy", roughness=2.0)
    with pytest.raises(ValueError, match="ior"):
        Material("m", "glass", ior=0.5)
    bad = np.zeros((3, 3))
    bad[1, 2] = np.inf
    with pytest.raises(ValueError, match=r"part 'p' normals: 1 non-finite value \(NaN or inf\)"):
        Part("p", np.zeros((3, 3)), bad, np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="part 'p' uvs must hold real numbers"):
        Part("p", np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 2), bool), [[0, 1, 2]])


def test_ground_parts_are_not_framed(tmp_path):
    doc = json.loads(json.dumps(GOOD))
    doc["parts"].append({"name": "ground", "mesh": "walls.obj"})
    doc["parts"].append({"name": "plinth", "mesh": "walls.obj", "focus": False})
    scene = load_scene(_write_scene(tmp_path / "s", doc))
    assert [p.focus for p in scene.parts] == [True, True, False, False]
    doc["parts"][-1]["focus"] = "no"
    (tmp_path / "s" / "scene.json").write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="focus"):
        load_scene(tmp_path / "s")


def test_gltf_scene_graph_transforms_are_applied(tmp_path):
    """A glTF with two nodes: node transforms end up in the part positions (relative layout kept)."""
    a = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    b = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="left", transform=trimesh.transformations.translation_matrix((-3.0, 0.5, 0.0)))
    scene.add_geometry(b, node_name="right", transform=trimesh.transformations.translation_matrix((3.0, 0.5, 0.0)))
    path = tmp_path / "two.gltf"
    scene.export(path)
    loaded = load_model(path, size=None)
    assert len(loaded.parts) == 2
    centres = sorted(float(p.positions[:, 0].mean()) for p in loaded.parts)
    np.testing.assert_allclose(centres, [-3.0, 3.0], atol=1e-5)
    lo, hi = loaded.bounds()
    np.testing.assert_allclose(hi - lo, [7.0, 1.0, 1.0], atol=1e-5)
