"""The shadow-map tap only where it can change the colour (``render.faces``: ``SunTaps``).

With sun shadows on, each part's triangles are split into those that need the tap and those that
provably do not — wholly off the shadow map (lit either way) or, on a flat diffuse part, with every
corner's eye-facing normal turned away from the sun (sun term 0) — and the latter are drawn with
the shadow-free variant.  Checked here: the linear frame is the frame with the tap everywhere (sun
at 5°–60°, a thin wall seen from its lit and its dark side, a ground far larger than the map), the
shadow is still there, and the split really leaves triangles without the tap.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.probe.layouts import latlong_directions
from relightviewer.render import OrbitCamera, RenderSettings, faces
from relightviewer.scene import Material, Part, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl

GREY = Material("grey", "diffuse", albedo=(0.6, 0.6, 0.6))
W = H = 96


def _grid_ground(half: float = 40.0, cells: int = 16) -> Part:
    """A flat ground of ``cells``² quads, far larger than the shadow map fitted to the wall."""
    t = np.linspace(-half, half, cells + 1)
    x, z = np.meshgrid(t, t)
    pos = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1).astype(np.float32)
    uv = np.stack([x.ravel(), z.ravel()], axis=1).astype(np.float32) / (2 * half)
    i = np.arange(cells * (cells + 1)).reshape(cells, cells + 1)[:, :cells].ravel()
    quads = np.stack([i, i + cells + 1, i + 1, i + 1, i + cells + 1, i + cells + 2], axis=1)
    normals = np.tile([0.0, 1.0, 0.0], (len(pos), 1)).astype(np.float32)
    return Part("ground", pos, normals, uv, quads.reshape(-1, 3).astype(np.uint32), GREY)


def _sun_probe(elevation_deg: float, height: int = 64) -> np.ndarray:
    """A dim uniform sky and a 2°-radius sun at ``elevation_deg`` towards +X."""
    e = np.radians(elevation_deg)
    s = np.array([np.cos(e), np.sin(e), 0.0])
    d = latlong_directions(height)
    sky = np.full(d.shape, 0.3, np.float32)
    sky[(d @ s) >= np.cos(np.radians(2.0))] += 3000.0
    return sky


def _scene() -> Scene:
    wall = quad("wall", (0, 0, 3), (0, 0, -6), (0, 4, 0), GREY)  # x = 0, one-sided in geometry, two-sided shading
    return Scene("taps", [_grid_ground(), wall])


def _frames(view, monkeypatch, everywhere: bool) -> list[np.ndarray]:
    if everywhere:  # the tap on every triangle: the frame before this optimisation
        monkeypatch.setattr(faces, "_needs_tap", lambda gp, f, sun: np.ones(len(f[0]), bool))
    out = []
    for elevation in (5.0, 30.0, 60.0):
        view.lighting.set_probe(f"sun{elevation}", _sun_probe(elevation))
        for azimuth in (90.0, -90.0, 30.0):  # the wall's sunlit side, its dark side, at an angle
            cam = OrbitCamera(azimuth=azimuth, elevation=35.0, distance=18.0, target=(0, 1, 0), fov_y=50.0)
            view.render(cam, RenderSettings(sun_shadows=True, occlusion=False, show_background=False), W, H)
            out.append(view.read_hdr().astype(np.float64))
    monkeypatch.undo()
    return out


def test_frames_equal_the_tap_everywhere(view, monkeypatch):
    view.set_scene(_scene())
    fast = _frames(view, monkeypatch, everywhere=False)
    view.set_scene(_scene())
    full = _frames(view, monkeypatch, everywhere=True)
    for a, b in zip(fast, full, strict=True):
        scale = max(float(b.max()), 1e-9)
        assert np.abs(a - b).max() <= 1e-6 * scale
    # the shadow is there: at a 30° sun, seen from the dark side, the ground behind the wall is darker
    dark_side = fast[4]
    assert dark_side.min() < 0.5 * np.percentile(dark_side[dark_side.sum(axis=2) > 0], 90)


def test_triangles_off_the_map_or_turned_from_the_sun_skip_the_tap(view):
    view.set_scene(_scene())
    view.lighting.set_probe("sun30", _sun_probe(30.0))
    cam = OrbitCamera(azimuth=-90.0, elevation=35.0, distance=18.0, target=(0, 1, 0), fov_y=50.0)  # the dark side
    view.render(cam, RenderSettings(sun_shadows=True, occlusion=False, show_background=False), W, H)
    order = view.renderer._face_order
    parts = {gp.part.name: gp for gp in view.renderer._parts}
    ground = order.draws(parts["ground"], True)
    with_tap = sum(c for _, c, tap in ground if tap) // 3
    without = sum(c for _, c, tap in ground if not tap) // 3
    assert with_tap > 0 and without > with_tap  # most of a 80 m ground is off a map fitted to a 6 m wall
    wall = order.draws(parts["wall"], True)
    assert all(not tap for _, _, tap in wall)  # seen from the side turned away from the sun
    # without shadows: one call of every triangle
    assert order.draws(parts["ground"], False) == [(0, -1, False)]
