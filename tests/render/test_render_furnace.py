"""White furnace: in a constant environment of radiance c no model pixel exceeds c (HDR readback)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.scene import Material, Part, Scene

pytestmark = pytest.mark.gl


def _sphere(name: str, centre, material: Material) -> Part:
    m = trimesh.creation.uv_sphere(radius=1.0, count=[24, 24])
    uv = np.stack([np.arctan2(m.vertices[:, 0], m.vertices[:, 2]) / (2 * np.pi) + 0.5,
                   m.vertices[:, 1] * 0.5 + 0.5], axis=1)
    return Part(name, m.vertices + np.asarray(centre), m.vertex_normals, uv, m.faces, material)


def furnace_scene() -> Scene:
    mats = [
        Material("white", "diffuse", albedo=(1.0, 1.0, 1.0)),
        Material("mirror", "mirror", albedo=(0.5, 0.5, 0.5), f0=(0.9, 0.6, 0.3)),
        Material("glass", "glass", ior=1.5, tint=(0.6, 0.7, 0.7)),
        Material("glossy", "glossy", albedo=(0.8, 0.8, 0.8), f0=(0.04, 0.04, 0.04), roughness=0.5),
    ]
    parts = [_sphere(m.name, (2.5 * (i - 1.5), 1.0, 0.0), m) for i, m in enumerate(mats)]
    return Scene("furnace", parts)


def _masks(view, cam, width, height, settings):
    """Model coverage: render with a sentinel background colour."""
    view.render(cam, settings.copy(show_background=False, background_color=(-1.0, -1.0, -1.0)), width, height)
    hdr = view.read_hdr()
    return ~np.all(hdr == -1.0, axis=-1)


@pytest.mark.parametrize("c", [1.0, 1.0e5])
@pytest.mark.parametrize("yaw", [0.0, 63.0])
def test_white_furnace_physical(view, c, yaw):
    view.set_scene(furnace_scene())
    view.lighting.set_probe("const", np.full((16, 32, 3), c, np.float32))
    assert view.renderer.compiled_variants == {"diffuse", "mirror", "glass", "glossy"}
    cam = OrbitCamera(azimuth=20.0, elevation=20.0, distance=12.0, target=(0.0, 1.0, 0.0))
    w, h = 160, 96
    settings = RenderSettings(shading="physical", env_yaw=yaw)
    model = _masks(view, cam, w, h, settings)
    assert 0.05 < model.mean() < 0.9
    view.render(cam, settings, w, h)
    hdr = view.read_hdr()
    # background pixels equal c (float32 target: 1e5 > float16's 65504 comes back exactly)
    np.testing.assert_allclose(hdr[~model], c, rtol=1e-6)
    # no model pixel brighter than the environment
    assert hdr[model].max() <= c * (1.0 + 1e-5)
    assert hdr[model].min() >= 0.0
    # the white diffuse sphere (leftmost) vanishes into the furnace: exactly c
    view.render(cam, settings.copy(material_override="diffuse"), w, h)
    np.testing.assert_allclose(view.read_hdr()[model], c, rtol=1e-4)


def test_thesis_shading_breaks_the_furnace(view):
    """The thesis's additive mix is kept for comparison: it is brighter than the environment,
    which shows the furnace test above can fail."""
    view.set_scene(furnace_scene())
    view.lighting.set_probe("const", np.full((16, 32, 3), 2.0, np.float32))
    cam = OrbitCamera(azimuth=0.0, elevation=10.0, distance=12.0, target=(0.0, 1.0, 0.0))
    settings = RenderSettings(shading="thesis", thesis_reflection=0.5)
    model = _masks(view, cam, 128, 64, settings)
    view.render(cam, settings, 128, 64)
    assert view.read_hdr()[model].max() > 2.0 * 1.2


@pytest.mark.parametrize("kind", ["diffuse", "mirror", "glass", "glossy"])
def test_furnace_every_material_override(view, kind):
    view.set_scene(furnace_scene())
    view.lighting.set_probe("const", np.full((6, 8, 8, 3), 3.0, np.float32))
    cam = OrbitCamera(azimuth=-35.0, elevation=40.0, distance=10.0, target=(0.0, 1.0, 0.0))
    settings = RenderSettings(material_override=kind)
    model = _masks(view, cam, 96, 64, settings)
    view.render(cam, settings, 96, 64)
    hdr = view.read_hdr()
    assert hdr[model].max() <= 3.0 * (1.0 + 1e-5)
    assert hdr[model].mean() > 0.5  # lit, not black
