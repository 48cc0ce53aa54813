"""Base colour exactly as the file says, per format (issue 12, item 3).

Each format gets a model with a known albedo: checked on the loaded part (CPU) and in the linear
frame — a front-facing quad under a constant white probe (radiance 1 everywhere) renders a
diffuse albedo ρ as ρ exactly with shading "physical".
"""

from __future__ import annotations

import base64
import io
import json
import struct
import warnings

import numpy as np
import pytest
import trimesh
from PIL import Image

from relightviewer.errors import FormatError
from relightviewer.scene import Scene, load_model, load_scene
from relightviewer.scene.loading import ModelColourWarning, srgb_to_linear

#: An sRGB code whose linear value is far from code/255 (0.5029 vs 0.7373): decoding mistakes show.
CODE = 188
LINEAR = float(srgb_to_linear(CODE / 255.0))

_QUAD_V = [(-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (1.0, 1.0, 0.0), (-1.0, 1.0, 0.0)]
_QUAD_VT = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]


def _obj_quad(path, mtl: str | None = None, material: str = "paint", uvs: bool = True) -> None:
    lines = [f"mtllib {mtl}"] if mtl else []
    lines += [f"v {x} {y} {z}" for x, y, z in _QUAD_V]
    if uvs:
        lines += [f"vt {u} {v}" for u, v in _QUAD_VT]
    lines += ["vn 0 0 1"]
    if mtl:
        lines += [f"usemtl {material}"]
    if uvs:
        lines += ["f 1/1/1 2/2/1 3/3/1", "f 1/1/1 3/3/1 4/4/1"]
    else:
        lines += ["f 1//1 2//1 3//1", "f 1//1 3//1 4//1"]
    path.write_text("\n".join(lines) + "\n")


def _trimesh_quad() -> trimesh.Trimesh:  # for PLY
    return trimesh.Trimesh(
        vertices=np.array(_QUAD_V), faces=np.array([[0, 1, 2], [0, 2, 3]]), vertex_normals=[[0, 0, 1]] * 4,
        process=False,
    )


def _constant_png(path, code=CODE) -> None:
    Image.fromarray(np.full((8, 8, 3), code, np.uint8)).save(path)


def _png_bytes(code=CODE) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.full((8, 8, 3), code, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def _write_gltf(path, materials: list[dict], material: int | None = 0, texture: bool = False) -> None:
    """A front-facing quad as glTF 2.0 written by hand (trimesh's exporter rounds colour factors to
    8 bits: 0.5 is written as 0.50196).  ``.glb``: JSON and BIN chunks; ``.gltf``: a data URI."""
    positions = np.array(_QUAD_V, np.float32)
    normals = np.tile(np.array([0.0, 0.0, 1.0], np.float32), (4, 1))
    uvs = np.array([(u, 1.0 - v) for u, v in _QUAD_VT], np.float32)  # glTF: v = 0 at the top
    faces = np.array([0, 1, 2, 0, 2, 3, 0, 0], np.uint16)  # padded to 4 bytes
    arrays = [positions.tobytes(), normals.tobytes(), uvs.tobytes(), faces.tobytes()]
    png = _png_bytes() if texture else b""
    views, offset = [], 0
    for data in [*arrays, png] if texture else arrays:
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
        offset += len(data) + (-len(data) % 4)
    blob = b"".join(d + b"\0" * (-len(d) % 4) for d in ([*arrays, png] if texture else arrays))
    views[3]["byteLength"] = 12
    prim = {"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3}
    if material is not None:
        prim["material"] = material
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": views,
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, -1, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"},
        ],
        "materials": materials,
        "meshes": [{"primitives": [prim]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    if texture:
        doc["images"] = [{"bufferView": 4, "mimeType": "image/png"}]
        doc["textures"] = [{"source": 0}]
    if str(path).endswith(".glb"):
        js = json.dumps(doc).encode()
        js += b" " * (-len(js) % 4)
        body = struct.pack("<I", len(js)) + b"JSON" + js + struct.pack("<I", len(blob)) + b"BIN\0" + blob
        path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    else:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        path.write_text(json.dumps(doc))


def _pbr(name: str, factor=None, texture: bool = False) -> dict:
    pbr = {} if factor is None else {"baseColorFactor": list(factor)}
    if texture:
        pbr["baseColorTexture"] = {"index": 0}
    return {"name": name, "pbrMetallicRoughness": pbr}


def _albedo(scene: Scene) -> np.ndarray:
    """The part's linear base colour: albedo × mean texture (the textures here are constant)."""
    (part,) = scene.parts
    tex = 1.0 if part.texture is None else part.texture.reshape(-1, 3).mean(axis=0)
    return np.asarray(part.material.albedo) * tex


# -- the models, each with the linear albedo its file states ------------------------------------------------


def case_obj_no_mtl(tmp_path):
    _obj_quad(tmp_path / "plain.obj")
    return tmp_path / "plain.obj", (1.0, 1.0, 1.0)


def case_obj_kd(tmp_path):
    (tmp_path / "paint.mtl").write_text("newmtl paint\nKa 0.1 0.1 0.1\nKd 0.25 0.5 0.75\nKs 0 0 0\n")
    _obj_quad(tmp_path / "kd.obj", mtl="paint.mtl")
    return tmp_path / "kd.obj", (0.25, 0.5, 0.75)


def case_obj_kd_no_uvs(tmp_path):
    (tmp_path / "paint.mtl").write_text("newmtl paint\nKd 0.3\n")  # one number: grey
    _obj_quad(tmp_path / "kd1.obj", mtl="paint.mtl", uvs=False)
    return tmp_path / "kd1.obj", (0.3, 0.3, 0.3)


def case_obj_map_kd(tmp_path):
    _constant_png(tmp_path / "paint.png")
    (tmp_path / "paint.mtl").write_text("newmtl paint\nKd 0.5 1.0 0.8\nmap_Kd paint.png\n")
    _obj_quad(tmp_path / "map.obj", mtl="paint.mtl")
    return tmp_path / "map.obj", (0.5 * LINEAR, LINEAR, 0.8 * LINEAR)  # map_Kd (sRGB) × Kd (linear)


def case_gltf_factor(tmp_path):
    _write_gltf(tmp_path / "factor.gltf", [_pbr("paint", (0.5, 0.25, 0.8, 1.0))])
    return tmp_path / "factor.gltf", (0.5, 0.25, 0.8)  # linear (glTF 2.0), not sRGB-decoded


def case_glb_factor(tmp_path):
    _write_gltf(tmp_path / "factor.glb", [_pbr("a", (0.9, 0.9, 0.9, 1.0)), _pbr("b", (0.123456, 0.5, 0.999, 1.0))],
                material=1)
    return tmp_path / "factor.glb", (0.123456, 0.5, 0.999)  # the file's floats, not trimesh's 8-bit copy


def case_glb_texture(tmp_path):
    _write_gltf(tmp_path / "tex.glb", [_pbr("paint", (0.5, 0.5, 0.5, 1.0), texture=True)], texture=True)
    return tmp_path / "tex.glb", (0.5 * LINEAR,) * 3  # texture (sRGB) × factor (linear)


def case_gltf_texture_no_factor(tmp_path):
    _write_gltf(tmp_path / "tex.gltf", [_pbr("paint", texture=True)], texture=True)
    return tmp_path / "tex.gltf", (LINEAR,) * 3


def case_gltf_no_material(tmp_path):
    _write_gltf(tmp_path / "bare.gltf", [], material=None)  # the glTF default material: white
    return tmp_path / "bare.gltf", (1.0, 1.0, 1.0)


def case_ply_vertex_colours(tmp_path):
    quad = _trimesh_quad()
    quad.visual = trimesh.visual.ColorVisuals(quad, vertex_colors=[[CODE, 100, 30, 255]] * 4)
    quad.export(tmp_path / "col.ply")
    return tmp_path / "col.ply", tuple(float(v) for v in srgb_to_linear(np.array([CODE, 100, 30]) / 255.0))


CASES = [case_obj_no_mtl, case_obj_kd, case_obj_kd_no_uvs, case_obj_map_kd, case_gltf_factor, case_glb_factor,
         case_glb_texture, case_gltf_texture_no_factor, case_gltf_no_material, case_ply_vertex_colours]


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.__name__[5:])
def test_loaded_albedo_is_the_files(tmp_path, case):
    path, expected = case(tmp_path)
    scene = load_model(path, size=None)
    np.testing.assert_allclose(_albedo(scene), expected, rtol=1e-6, atol=1e-7)


def test_obj_without_mtl_has_no_placeholder_texture(tmp_path):
    """trimesh gives UVs without a material a 2×2 grey (100/255) image: not the file's colour."""
    path, _ = case_obj_no_mtl(tmp_path)
    assert isinstance(trimesh.load(path, process=False).visual.material.image, Image.Image)  # the trap
    part = load_model(path, size=None).parts[0]
    assert part.texture is None and part.material.albedo == (1.0, 1.0, 1.0)
    assert part.uvs.std() > 0.1  # the UVs are kept


def test_varying_vertex_colours_warn_and_give_the_mean(tmp_path):
    quad = _trimesh_quad()
    quad.visual = trimesh.visual.ColorVisuals(quad, vertex_colors=[[255, 0, 0, 255], [0, 0, 0, 255]] * 2)
    quad.export(tmp_path / "two.ply")
    with pytest.warns(ModelColourWarning, match="two.ply: 2 different vertex colours"):
        scene = load_model(tmp_path / "two.ply", size=None)
    assert scene.parts[0].material.albedo == pytest.approx((0.5, 0.0, 0.0))


def test_ply_without_colours_is_white(tmp_path):
    _trimesh_quad().export(tmp_path / "plain.ply")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_model(tmp_path / "plain.ply", size=None).parts[0].material.albedo == (1.0, 1.0, 1.0)


def test_scene_json_part_without_material_keeps_the_files_kd(tmp_path):
    path, expected = case_obj_kd(tmp_path)
    (tmp_path / "scene.json").write_text(json.dumps({"version": 1, "parts": [{"name": "q", "mesh": path.name}]}))
    np.testing.assert_allclose(_albedo(load_scene(tmp_path)), expected, rtol=1e-6)
    doc = {"version": 1, "parts": [{"name": "q", "mesh": path.name, "material": "m"}],
           "materials": {"m": {"type": "diffuse", "albedo": [0.9, 0.9, 0.9]}}}
    (tmp_path / "scene.json").write_text(json.dumps(doc))
    np.testing.assert_allclose(_albedo(load_scene(tmp_path)), 0.9, rtol=1e-6)  # scene.json's material wins


@pytest.mark.parametrize("name", ["house1_baked.obj", "house3_baked.obj"])
def test_shipped_houses_have_albedo_one_without_their_texture(shared_data, name):
    """Both family-houses OBJs have UVs and no .mtl: no placeholder (it made them 7.85× too dark)."""
    scene = load_model(shared_data / "models" / "family-houses" / name)
    assert all(p.texture is None and p.material.albedo == (1.0, 1.0, 1.0) for p in scene.parts)


def test_garbage_obj_is_a_format_error_naming_the_file(tmp_path):
    path = tmp_path / "garbage.obj"
    path.write_bytes(np.random.default_rng(1).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    with pytest.raises(FormatError, match=r"garbage.obj: not an OBJ model: binary data") as info:
        load_model(path)
    assert "charset" not in str(info.value) and "Module" not in str(info.value)


def test_latin1_obj_comment_still_loads(tmp_path):
    """Text that is not UTF-8 (an accented comment in Latin-1) is still an OBJ."""
    path = tmp_path / "latin.obj"
    _obj_quad(path)
    path.write_bytes("# mod\xe8le\n".encode("latin-1") + path.read_bytes())
    try:
        scene = load_model(path, size=None)
    except FormatError as exc:  # trimesh needs charset_normalizer to guess the encoding: say so clearly
        assert "latin.obj" in str(exc) and "optional package" in str(exc)
    else:
        assert len(scene.parts[0].indices) == 2


# -- in the linear frame ---------------------------------------------------------------------------------


def _render_centre(scene: Scene) -> np.ndarray:
    from relightviewer.render import OrbitCamera, RenderSettings
    from relightviewer.render.headless import HeadlessGLError, render_offscreen

    lo, hi = scene.bounds()
    cam = OrbitCamera(azimuth=0.0, elevation=0.0, distance=4.0, target=(lo + hi) / 2.0, fov_y=40.0)
    white = np.ones((16, 32, 3), np.float32)
    try:
        _, hdr = render_offscreen(scene, RenderSettings(shading="physical"), 33, 33, camera=cam, probe=white)
    except HeadlessGLError as exc:
        pytest.skip(f"no EGL OpenGL context: {exc}")
    return hdr[16, 16]


@pytest.mark.gl
@pytest.mark.parametrize("case", CASES, ids=lambda c: c.__name__[5:])
def test_rendered_albedo_in_the_linear_frame(tmp_path, case):
    path, expected = case(tmp_path)
    np.testing.assert_allclose(_render_centre(load_model(path, size=None)), expected, rtol=2e-3, atol=1e-4)
