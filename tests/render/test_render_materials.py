"""Materials, shader variants, the wall-texture switch and the probe switch."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.scene import Material, ProbeSource, Scene, TextureSet
from relightviewer.scene.procedural import procedural_scene, quad

pytestmark = pytest.mark.gl

FRONT = OrbitCamera(azimuth=0.0, elevation=0.0, distance=3.0, target=(0.0, 0.0, 0.0), fov_y=30.0)


def _front_quad(material: Material, **kw):
    return quad("q", (-1.0, -1.0, 0.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0), material, **kw)


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_only_present_variants_are_compiled(view):
    view.set_scene(Scene("d", [_front_quad(Material("d", "diffuse"))]))
    assert view.renderer.compiled_variants == {"diffuse"}
    view.set_scene(procedural_scene())
    assert view.renderer.compiled_variants == {"diffuse", "glass"}
    view.render(FRONT, RenderSettings(material_override="glossy"), 16, 16)  # on demand
    assert "glossy" in view.renderer.compiled_variants


def test_perfect_mirror_reflects_the_environment(view, smooth_probe, smooth_fn):
    """f0 = 1: the pixel is L(reflect(view, n)); at the centre of a quad facing the camera, +Z."""
    view.set_scene(Scene("m", [_front_quad(Material("m", "mirror", albedo=(0, 0, 0), f0=(1.0, 1.0, 1.0)))]))
    view.lighting.set_probe("smooth", smooth_probe)
    view.render(FRONT, RenderSettings(), 33, 33)
    hdr = view.read_hdr()
    eye = FRONT.eye()
    # per pixel: the point on the plane z = 0 and its reflected view direction
    d = FRONT.pixel_directions(33, 33)
    t = -eye[2] / d[..., 2]
    p = eye + t[..., None] * d
    inside = (np.abs(p[..., 0]) < 0.95) & (np.abs(p[..., 1]) < 0.95)
    r = d * np.array([1.0, 1.0, -1.0])
    np.testing.assert_allclose(hdr[inside], smooth_fn(r[inside]), rtol=1e-2)


def test_glass_fresnel_grows_toward_grazing(view):
    """In an environment bright above the horizon and black below, a glass floor seen at grazing
    angle reflects more of the sky than seen from above (Fresnel)."""
    sky = np.zeros((32, 64, 3), np.float32)
    sky[:16] = 1.0
    floor = quad("floor", (-50, 0, 50), (100, 0, 0), (0, 0, -100), Material("g", "glass", tint=(0, 0, 0)))
    view.set_scene(Scene("glass", [floor]))
    view.lighting.set_probe("sky", sky)
    top = OrbitCamera(azimuth=0.0, elevation=89.0, distance=5.0, target=(0, 0, 0), fov_y=10.0)
    grazing = OrbitCamera(azimuth=0.0, elevation=5.0, distance=5.0, target=(0, 0, 0), fov_y=2.0)
    view.render(top, RenderSettings(), 8, 8)
    f_top = view.read_hdr()[4, 4, 0]
    view.render(grazing, RenderSettings(), 8, 8)
    f_grazing = view.read_hdr()[4, 4, 0]
    assert f_top == pytest.approx(0.04, abs=0.005)  # ((1.5 - 1)/(1.5 + 1))^2
    assert f_grazing > 0.4


def _wall_scene():
    ts = TextureSet(
        radiance=np.full((4, 4, 3), (500.0, 0.0, 0.0), np.float32),
        reflectance=np.full((4, 4, 3), (0.0, 0.5, 0.0), np.float32),
        texture=np.full((4, 4, 3), (0.0, 0.0, 0.25), np.float32),
    )
    wall = _front_quad(Material("w", "diffuse"), texture_set="wall")
    return Scene("wall", [wall], texture_sets={"wall": ts})


@pytest.mark.parametrize("mode, channel", [("radiance", 0), ("reflectance", 1), ("texture", 2)])
def test_wall_switch(view, mode, channel):
    view.set_scene(_wall_scene())
    view.lighting.set_probe("white", np.ones((8, 16, 3), np.float32))
    view.render(FRONT, RenderSettings(wall_mode=mode), 32, 32)
    c = view.read_hdr()[16, 16]
    assert np.argmax(c) == channel and c[channel] > 0
    assert np.count_nonzero(c > 1e-6) == 1


def test_wall_compare_mode_shows_thirds_along_u(view):
    view.set_scene(_wall_scene())
    view.lighting.set_probe("white", np.ones((8, 16, 3), np.float32))
    cam = OrbitCamera(azimuth=0.0, elevation=0.0, distance=2.0, target=(0, 0, 0), fov_y=40.0)
    view.render(cam, RenderSettings(wall_mode="compare"), 90, 30)
    row = view.read_hdr()[15]
    # the quad spans x in [-1, 1]; find the columns by projecting
    xs = np.array([-2 / 3, 0.0, 2 / 3])
    cols = [int(round(45 + 45 * x / (2.0 * np.tan(np.radians(20.0)) * 3.0))) for x in xs]
    assert [int(np.argmax(row[c])) for c in cols] == [0, 1, 2]
    # the radiance map is normalised to its bright end: 500 -> 1, lit by E/pi = 1
    assert row[cols[0], 0] == pytest.approx(1.0, rel=1e-3)


def test_probe_switch_by_settings(view):
    scene = Scene(
        "two probes",
        [_front_quad(Material("d", "diffuse"))],
        probes=[ProbeSource("dim", image=np.full((8, 16, 3), 0.5, np.float32)),
                ProbeSource("bright", image=np.full((8, 16, 3), 4.0, np.float32))],
        default_probe="dim",
    )
    view.set_scene(scene)
    assert view.lighting.current_probe == "dim"
    view.render(FRONT, RenderSettings(), 8, 8)
    assert view.read_hdr()[4, 4, 0] == pytest.approx(0.5, rel=1e-4)
    view.render(FRONT, RenderSettings(probe="bright"), 8, 8)
    assert view.read_hdr()[4, 4, 0] == pytest.approx(4.0, rel=1e-4)
    assert set(view.lighting.probe_names()) >= {"dim", "bright"}
    from relightviewer.errors import InputError

    with pytest.raises(InputError, match="no probe named 'nope'"):
        view.render(FRONT, RenderSettings(probe="nope"), 8, 8)


def test_default_scene_renders(view):
    scene = procedural_scene()
    view.set_scene(scene)
    cam = OrbitCamera()
    cam.frame(*scene.bounds(focus_only=True))
    for mode in ("radiance", "reflectance", "texture", "compare"):
        view.render(cam, RenderSettings(wall_mode=mode, exposure=-1.0), 64, 36)
        ldr = view.read_ldr()
        assert ldr.std() > 5  # not blank
        assert np.isfinite(view.read_hdr()).all()


@pytest.mark.parametrize("roughness, expected", [(0.0, 1.0), (0.5, 3.0), (0.625, 3.5), (1.0, 5.0)])
def test_glossy_uses_the_given_prefiltered_levels(view, roughness, expected):
    """Glossy reflection interpolates the given glossy levels at roughness·(levels − 1)."""
    n = 16
    env = np.full((6, n, n, 3), 1.0, np.float32)
    levels = [np.full((6, max(n >> k, 1), max(n >> k, 1), 3), float(k + 1), np.float32) for k in range(5)]
    mat = Material("g", "glossy", albedo=(0.0, 0.0, 0.0), f0=(1.0, 1.0, 1.0), roughness=roughness)
    view.set_scene(Scene("g", [_front_quad(mat)]))
    view.lighting.set_probe("glossy", env, glossy_levels=levels)
    view.render(FRONT, RenderSettings(), 9, 9)
    assert len(view.frame.environment.glossy) == 5
    assert view.read_hdr()[4, 4, 0] == pytest.approx(expected, rel=1e-3)


def test_glossy_without_levels_reads_the_mip_chain(view, smooth_probe):
    """Without glossy levels, roughness 1 reads the environment's last mip level: the mean of
    the cube face the reflected ray hits (+Z for a quad facing the camera)."""
    from relightviewer.lighting.probes import probe_to_cube

    mat = Material("g", "glossy", albedo=(0.0, 0.0, 0.0), f0=(1.0, 1.0, 1.0), roughness=1.0)
    view.set_scene(Scene("g", [_front_quad(mat)]))
    view.lighting.set_probe("smooth", smooth_probe)
    view.render(FRONT, RenderSettings(), 9, 9)
    cube = probe_to_cube(smooth_probe)
    np.testing.assert_allclose(view.read_hdr()[4, 4], cube[4].reshape(-1, 3).mean(axis=0), rtol=2e-3)


def test_glossy_levels_are_checked(view):
    from relightviewer.errors import InputError

    env = np.ones((6, 8, 8, 3), np.float32)
    with pytest.raises(InputError, match="glossy level"):
        view.lighting.set_probe("bad", env, glossy_levels=[env, np.ones((5, 8, 8, 3), np.float32)])
    with pytest.raises(InputError, match="at most 16"):
        view.lighting.set_probe("bad", env, glossy_levels=[env] * 17)


def test_set_wall_texture_and_invalidate(view):
    view.set_scene(_wall_scene())
    view.lighting.set_probe("white", np.ones((8, 16, 3), np.float32))
    view.render(FRONT, RenderSettings(wall_mode="texture"), 16, 16)
    assert view.read_hdr()[8, 8, 2] == pytest.approx(0.25, rel=1e-3)
    view.renderer.set_wall_texture("texture", np.full((2, 2, 3), (0.5, 0.0, 0.0), np.float32))
    view.render(FRONT, RenderSettings(wall_mode="texture"), 16, 16)
    np.testing.assert_allclose(view.read_hdr()[8, 8], [0.5, 0.0, 0.0], atol=1e-4)
    # in-place edits need invalidate(textures=True)
    view.scene.texture_sets["wall"].texture[:] = (0.0, 0.125, 0.0)
    view.renderer.invalidate(textures=True)
    view.render(FRONT, RenderSettings(wall_mode="texture"), 16, 16)
    np.testing.assert_allclose(view.read_hdr()[8, 8], [0.0, 0.125, 0.0], atol=1e-4)
    from relightviewer.errors import InputError

    with pytest.raises(InputError, match="non-finite"):
        view.renderer.set_wall_texture("reflectance", np.full((2, 2, 3), np.nan, np.float32))


@pytest.mark.parametrize("suffix", [".glb", ".obj"])
def test_texture_orientation_through_trimesh(view, tmp_path, suffix):
    """An image's top row lands at the top of a model whose UVs put v = 1 at the top (OBJ/GL
    convention), for a glTF (v flipped by the format) and an OBJ alike."""
    import trimesh
    from PIL import Image

    from relightviewer.scene import load_model

    verts = np.array([[-1, 0, 0], [1, 0, 0], [1, 2, 0], [-1, 2, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    img = np.zeros((8, 8, 3), np.uint8)
    img[:4] = (255, 0, 0)  # top half red
    img[4:] = (0, 0, 255)  # bottom half blue
    mesh = trimesh.Trimesh(verts, faces, process=False)
    mesh.visual = trimesh.visual.TextureVisuals(
        uv=uv, material=trimesh.visual.material.SimpleMaterial(image=Image.fromarray(img)))
    path = tmp_path / f"quad{suffix}"
    mesh.export(path)
    scene = load_model(path, size=2.0)
    view.set_scene(scene)
    view.lighting.set_probe("white", np.ones((8, 16, 3), np.float32))
    cam = OrbitCamera(azimuth=0.0, elevation=0.0, distance=4.0, target=(0.0, 1.0, 0.0), fov_y=40.0)
    view.render(cam, RenderSettings(), 32, 32)
    hdr = view.read_hdr()
    assert np.argmax(hdr[10, 16]) == 0  # upper half of the image: red
    assert np.argmax(hdr[22, 16]) == 2  # lower half: blue
