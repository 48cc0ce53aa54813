"""Sun shadows: the probe's sun as a shadowed directional light, its energy taken out of the probe.

Physics checked (EGL, llvmpipe):

* an unshadowed plane gets the same irradiance with the sun split out (SH of the sun-free
  remainder + the directional sun) as the exact irradiance of the full probe (brute-force sum
  over its pixels) — within 0.1 % (measured ≤ 0.03 %) on planes whose horizon is more than
  2.5 sun radii from the sun (a disc cut by the horizon is not a directional light), where
  order-2 SH of the full probe itself is 0.2–43 % off (it rings around a sun);
* a point behind an occluder is darker by exactly the sun's share ``ρ/π · cos θ · E_sun``;
* the background still shows the sun: the disc at its radiance ``E_sun / Ω_sun``;
* shadows off, or a probe without a sun, draws the frame of before (same programs, same pixels).
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.diffuse.sun import detect_sun
from relightviewer.lighting.probes import split_probe_sun
from relightviewer.probe.layouts import latlong_directions, latlong_solid_angles
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.scene import Material, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl

ALBEDO = (0.7, 0.6, 0.5)
SUN_DIR = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)  # 45° above the horizon, towards +X
SUN_RADIUS = np.radians(2.0)
SUN_RADIANCE = np.array([4000.0, 3600.0, 3000.0])


def _sunny_probe(smooth_fn, sun_dir=SUN_DIR, height=128) -> np.ndarray:
    """A smooth sky plus a sun disc of radius 2° carrying about 80 % of the power."""
    d = latlong_directions(height)
    sky = 0.5 * smooth_fn(d)
    disc = (d @ sun_dir) >= np.cos(SUN_RADIUS)
    sky[disc] += SUN_RADIANCE
    return sky.astype(np.float32)


def _exact_irradiance(latlong: np.ndarray, n: np.ndarray) -> np.ndarray:
    d = latlong_directions(latlong.shape[0])
    w = latlong_solid_angles(latlong.shape[0]) * np.maximum(d @ n, 0.0)
    return np.einsum("hw,hwc->c", w, latlong.astype(np.float64))


def _facing_quad(n: np.ndarray, size: float = 2.0):
    helper = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return quad("quad", -(u + v) * size / 2, size * u, size * v, Material("m", "diffuse", albedo=ALBEDO))


def _camera_facing(n: np.ndarray) -> OrbitCamera:
    el = np.degrees(np.arcsin(np.clip(n[1], -1, 1)))
    az = np.degrees(np.arctan2(n[0], n[2]))
    return OrbitCamera(azimuth=az, elevation=el, distance=4.0, target=(0.0, 0.0, 0.0), fov_y=30.0, max_elevation=89.9)


def _project(cam: OrbitCamera, p, w: int, h: int) -> tuple[int, int]:
    """World point → (row, col) of the pixel it falls in (row 0 = top)."""
    clip = cam.view_projection(w / h).astype(np.float64) @ np.append(np.asarray(p, np.float64), 1.0)
    ndc = clip[:2] / clip[3]
    col = int((ndc[0] * 0.5 + 0.5) * w)
    row = int((1.0 - (ndc[1] * 0.5 + 0.5)) * h)
    return row, col


NORMALS = [(0, 1, 0), (1, 0.2, 0), (0.3, 0.5, 0.8), (-1, 0.1, 0.2), (0.3, 0, 1)]


def test_unshadowed_plane_same_irradiance_with_sun_split_out(view, smooth_fn):
    """Split (remainder's diffuse model + directional sun) vs exact irradiance of the full probe:
    within 0.1 % (stated tolerance) with shadows on and off alike (the sun is split off either
    way); the full probe's plain SH, the viewer's diffuse light before issue 12, is worse."""
    from relightviewer.diffuse.sh import sh_evaluate, sh_irradiance_coeffs, sh_project

    probe = _sunny_probe(smooth_fn)
    sun = detect_sun(probe)
    assert sun is not None and sun.power_fraction > 0.5
    view.lighting.set_probe("sunny", probe)
    errors_split, errors_unshadowed, errors_sh = [], [], []
    for normal in NORMALS:
        n = np.asarray(normal, np.float64)
        n /= np.linalg.norm(n)
        # the horizon of every plane tested is more than two sun radii from the sun
        assert abs(float(n @ SUN_DIR)) > np.sin(2.5 * SUN_RADIUS)
        view.set_scene(Scene("quad", [_facing_quad(n)]))
        cam = _camera_facing(n)
        expected = np.asarray(ALBEDO) * _exact_irradiance(probe, n) / np.pi
        got = {}
        for shadows in (True, False):
            view.render(cam, RenderSettings(sun_shadows=shadows), 48, 48)
            got[shadows] = view.read_hdr()[18:30, 18:30].reshape(-1, 3).astype(np.float64)
        assert view.last_lighting["shadows"] is False
        # the split frame is uniform (no acne: the plane does not shadow itself)
        assert np.ptp(got[True], axis=0).max() <= 1e-4 * got[True].max()
        errors_split.append(np.abs(got[True].mean(0) / expected - 1).max())
        errors_unshadowed.append(np.abs(got[False].mean(0) / expected - 1).max())
        whole_sh = np.maximum(sh_evaluate(sh_irradiance_coeffs(sh_project(probe, 2)), n), 0.0)
        errors_sh.append(np.abs(np.asarray(ALBEDO) * whole_sh / np.pi / expected - 1).max())
    assert max(errors_split) < 1e-3, errors_split  # measured ≤ 0.03 %
    assert max(errors_unshadowed) < 1e-3, errors_unshadowed
    assert max(errors_sh) > 3 * max(errors_split), (errors_sh, errors_split)


@pytest.mark.parametrize("softness", [1.0, 0.0, 4.0])
def test_point_behind_an_occluder_is_darker_by_the_suns_share(view, smooth_fn, softness):
    """A wall (x = 0, 4 m high) on a ground plane, the sun 45° up towards +X: the ground behind
    the wall (−4 < x < 0) loses exactly ρ/π · cos θ · E_sun, the ground in front keeps it.
    Softness ≤ 1 is one hardware-compared 2×2 tap (``SHADOW_SINGLE_TAP``), more is four."""
    probe = _sunny_probe(smooth_fn)
    _, rem_sh, sun = split_probe_sun(probe, "latlong", window=None)
    ground = quad("ground", (-10, 0, 10), (20, 0, 0), (0, 0, -20), Material("g", "diffuse", albedo=ALBEDO))
    wall = quad("wall", (0, 0, 3), (0, 0, -6), (0, 4, 0), Material("w", "diffuse", albedo=ALBEDO))
    view.set_scene(Scene("wall", [ground, wall]))
    view.lighting.set_probe("sunny", probe)
    w = h = 160
    cam = OrbitCamera(azimuth=0.0, elevation=89.9, distance=30.0, target=(0, 0, 0), fov_y=40.0, max_elevation=89.9)
    view.render(cam, RenderSettings(sun_shadows=True, shadow_softness=softness), w, h)
    assert ("SHADOW_SINGLE_TAP" in str(view.renderer.compiled_defines)) == (softness <= 1)
    lit = view.last_lighting
    assert (lit["probes"], lit["weight"], lit["sun"], lit["shadows"]) == (("sunny (sun split off)",), 0.0, True, True)
    hdr = view.read_hdr().astype(np.float64)
    up = np.array([0.0, 1.0, 0.0])
    from relightviewer.diffuse.sh import sh_evaluate

    e_rem = np.maximum(sh_evaluate(rem_sh, up), 0.0)
    e_sun = float(up @ sun.direction) * np.asarray(sun.irradiance)
    albedo = np.asarray(ALBEDO)

    def at(x, z):
        return hdr[_project(cam, (x, 0.0, z), w, h)]

    for z in (-2.0, 0.0, 1.5):
        for x in (-3.3, -2.0, -0.8):   # in the shadow
            np.testing.assert_allclose(at(x, z), albedo * e_rem / np.pi, rtol=2e-3)
        for x in (0.8, 3.0, -5.0):     # lit: in front of the wall, beyond the shadow's end
            np.testing.assert_allclose(at(x, z), albedo * (e_rem + e_sun) / np.pi, rtol=2e-3)
    # the lit ground is within 0.5 % of the full probe's exact irradiance (nothing shadows it)
    np.testing.assert_allclose(at(3.0, 0.0), albedo * _exact_irradiance(probe, up) / np.pi, rtol=5e-3)
    # and the sun's share is most of it: the shadow is clearly darker
    assert (at(-2.0, 0.0) < 0.5 * at(3.0, 0.0)).all()


def test_background_shows_the_sun_disc(view, smooth_fn):
    probe = _sunny_probe(smooth_fn)
    sun = detect_sun(probe)
    view.lighting.set_probe("sunny", probe)
    el = np.degrees(np.arcsin(SUN_DIR[1]))
    az = np.degrees(np.arctan2(SUN_DIR[0], SUN_DIR[2]))
    # the camera sits on the far side so that it looks along +SUN_DIR at the sun
    cam = OrbitCamera(azimuth=az + 180.0, elevation=-el, distance=5.0, target=(0, 0, 0), fov_y=20.0)
    view.render(cam, RenderSettings(sun_shadows=True, show_model=False), 64, 64)
    assert view.last_lighting["sun"] is True
    hdr = view.read_hdr().astype(np.float64)
    disc = sun.irradiance / sun.solid_angle + sun.fill
    np.testing.assert_allclose(hdr[32, 32], disc, rtol=0.05)  # the centre of the view: the disc
    assert hdr[2, 2].max() < 10.0                                  # 13° off: the sky
    # the disc holds the sun's power: Σ (L − sky) Δω over the frame ≈ E_sun
    d = cam.pixel_directions(64, 64)
    fov = np.radians(20.0)
    pixel_sr = (2 * np.tan(fov / 2) / 64) ** 2 * (d @ cam.basis()[2]) ** 3
    excess = np.clip(hdr - sun.fill, 0, None) * (hdr.max(axis=2, keepdims=True) > 100)
    np.testing.assert_allclose((excess * pixel_sr[..., None]).sum((0, 1)), sun.irradiance, rtol=0.1)


def test_shadows_off_is_the_previous_frame(view, smooth_fn, smooth_probe):
    n = np.array([0.3, 0.5, 0.8])
    n /= np.linalg.norm(n)
    glass = _facing_quad(n, 1.0)
    glass.material = Material("glass", "glass")
    scene = Scene("two", [_facing_quad(n), glass])
    view.set_scene(scene)
    cam = _camera_facing(n)
    view.lighting.set_probe("sunny", _sunny_probe(smooth_fn))
    view.render(cam, RenderSettings(), 40, 40)
    before = view.read_hdr()
    programs_before = view.renderer.compiled_defines
    assert view.last_lighting["sun"]  # the sun is a directional light with shadows off too
    view.render(cam, RenderSettings(sun_shadows=True), 40, 40)
    # shadows only add visibility: the glass casts none, so nothing changes
    np.testing.assert_array_equal(view.read_hdr(), before)
    assert view.last_lighting["shadows"]
    view.render(cam, RenderSettings(sun_shadows=False), 40, 40)
    np.testing.assert_array_equal(view.read_hdr(), before)
    # a probe without a sun: shadows on changes nothing, and no sun variant is compiled for it
    view.lighting.set_probe("smooth", smooth_probe)
    view.render(cam, RenderSettings(), 40, 40)
    plain = view.read_hdr()
    n_programs = len(view.renderer.compiled_defines)
    view.render(cam, RenderSettings(sun_shadows=True), 40, 40)
    np.testing.assert_array_equal(view.read_hdr(), plain)
    assert len(view.renderer.compiled_defines) == n_programs
    assert view.last_lighting["sun"] is False
    assert any("SUN_LIGHT" in dict(d) for f, d in programs_before)


def test_shadow_map_is_kept_until_the_sun_moves(view, smooth_fn):
    probe = _sunny_probe(smooth_fn)
    ground = quad("ground", (-5, 0, 5), (10, 0, 0), (0, 0, -10), Material("g", "diffuse"))
    view.set_scene(Scene("g", [ground]))
    view.lighting.set_probe("sunny", probe)
    cam = OrbitCamera(azimuth=10.0, elevation=40.0, distance=12.0, target=(0, 0, 0))
    s = RenderSettings(sun_shadows=True)
    view.render(cam, s, 32, 32)
    passes = view.stats["shadow_passes"]
    splits = view.stats["sun_splits"]
    cam.azimuth = 40.0
    view.render(cam, s, 32, 32)
    assert view.stats["shadow_passes"] == passes and view.stats["sun_splits"] == splits
    view.render(cam, s.copy(env_yaw=30.0), 32, 32)   # the sun turns with the environment
    assert view.stats["shadow_passes"] == passes + 1


@pytest.mark.parametrize("kind", ["mirror", "glass", "glossy"])
def test_shiny_materials_reflect_the_split_sun(view, smooth_fn, kind):
    """Every material variant compiles with the sun, shadows and a blend, and a shiny plane
    facing the mirror direction of the sun shows it (disc or GGX highlight), finite."""
    n = np.array([0.0, 1.0, 0.0])
    plane = _facing_quad(n, 4.0)
    plane.material = Material("shiny", kind, roughness=0.2)
    view.set_scene(Scene("shiny", [plane]))
    probe = _sunny_probe(smooth_fn)
    view.lighting.set_probe("sunny", probe)
    view.lighting.set_probe("sunny too", probe)
    # the camera sees the plane along the sun's mirror direction: eye = reflect(-s)
    el = np.degrees(np.arcsin(SUN_DIR[1]))
    cam = OrbitCamera(azimuth=-90.0, elevation=el, distance=4.0, target=(0, 0, 0), fov_y=20.0)
    view.render(cam, RenderSettings(sun_shadows=False), 32, 32)
    whole = view.read_hdr()[16, 16].astype(np.float64)
    view.lighting.set_blend("sunny", "sunny too", 0.5)
    view.render(cam, RenderSettings(sun_shadows=True), 32, 32)
    assert view.last_lighting["shadows"] and len(view.last_lighting["probes"]) == 2
    split = view.read_hdr().astype(np.float64)
    assert np.isfinite(split).all()
    # the sun's reflection is there in both (it carries most of the light at this pixel)
    assert split[16, 16].max() > 20.0 and whole.max() > 20.0


def test_large_probe_is_split_from_its_cube(view, smooth_fn, monkeypatch):
    """A probe too large to keep a reference to is split from its cube map: the same sun
    (direction within 1°, power within 1 %; measured 0.01°, 0.02 %) as from the source."""
    import relightviewer.lighting.session as mod

    probe = _sunny_probe(smooth_fn)
    ground = quad("ground", (-5, 0, 5), (10, 0, 0), (0, 0, -10), Material("g", "diffuse"))
    view.set_scene(Scene("g", [ground]))
    cam = OrbitCamera(azimuth=10.0, elevation=40.0, distance=12.0, target=(0, 0, 0))
    view.lighting.set_probe("kept", probe)
    view.render(cam, RenderSettings(sun_shadows=True), 16, 16)
    kept = view.frame.sun
    monkeypatch.setattr(mod, "_MAX_KEPT_SOURCE_BYTES", 0)
    view.lighting.set_probe("from the cube", probe)
    assert view.lighting.cpu_probe("from the cube").source is None
    view.render(cam, RenderSettings(sun_shadows=True), 16, 16)
    back = view.frame.sun
    assert view.last_lighting["probes"] == ("from the cube (sun split off)",)
    assert np.degrees(np.arccos(np.clip(kept.direction @ back.direction, -1, 1))) < 1.0
    np.testing.assert_allclose(back.irradiance, kept.irradiance, rtol=0.01)  # measured 0.02 %


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_default_scene_building_shades_the_ground(view):
    """The default scene in the early-morning sky: ground the building hides from the sun gets
    the sky's share only (< 70 % of the unshadowed frame there), open ground keeps the frame
    without shadows (the sun is the same directional light either way)."""
    from relightviewer.scene import default_scene

    scene = default_scene()
    view.set_scene(scene)
    view.lighting.select("early morning")
    w, h = 240, 240
    cam = OrbitCamera(azimuth=0.0, elevation=89.9, distance=110.0, target=(-10.0, 0.0, 0.0), fov_y=45.0,
                      max_elevation=89.9)
    view.render(cam, RenderSettings(sun_shadows=False), w, h)
    off = view.read_hdr().astype(np.float64)
    view.render(cam, RenderSettings(sun_shadows=True), w, h)
    on = view.read_hdr().astype(np.float64)
    assert view.last_lighting["shadows"]
    sun = view.frame.sun
    s = np.asarray(sun.direction)
    lo, hi = scene.bounds(focus_only=True)
    edge = np.array([lo[0] + 0.3, 0.5 * hi[1], 0.5 * (lo[2] + hi[2])])   # inside the west wall, mid-height
    shadowed = edge - s * (edge[1] / s[1])                                # its shadow on the ground
    assert shadowed[0] < lo[0] - 3.0                                      # outside the footprint
    lit = shadowed + np.array([0.0, 0.0, 18.0])
    ratio_shadow = on[_project(cam, shadowed, w, h)] / off[_project(cam, shadowed, w, h)]
    ratio_lit = on[_project(cam, lit, w, h)] / off[_project(cam, lit, w, h)]
    # the same ground pixel, so its texture cancels: on / off = (E_rem + [lit] s_y E_sun) / (E_rem + s_y E_sun)
    from relightviewer.diffuse.sh import sh_evaluate

    up = np.array([0.0, 1.0, 0.0])
    frame = view.frame
    if frame.irradiance is not None:  # the exact irradiance cube: +Y face, its centre (bilinear)
        c = frame.irradiance.size // 2
        e_rem = frame.irradiance.cube[2, c - 1:c + 1, c - 1:c + 1].reshape(-1, 3).mean(axis=0).astype(np.float64)
    else:
        e_rem = np.maximum(sh_evaluate(frame.irradiance_sh, up), 0.0)
    e_sun = s[1] * np.asarray(sun.irradiance)
    np.testing.assert_allclose(ratio_shadow, e_rem / (e_rem + e_sun), rtol=1e-2)
    np.testing.assert_allclose(ratio_lit, 1.0, atol=1e-3)
    assert (ratio_shadow < 0.7).all(), ratio_shadow


def test_glass_casts_no_shadow_until_it_is_made_opaque(view, smooth_fn):
    probe = _sunny_probe(smooth_fn)
    ground = quad("ground", (-10, 0, 10), (20, 0, 0), (0, 0, -20), Material("g", "diffuse", albedo=ALBEDO))
    pane = quad("pane", (0, 0, 3), (0, 0, -6), (0, 4, 0), Material("glass", "glass"))
    view.set_scene(Scene("pane", [ground, pane]))
    view.lighting.set_probe("sunny", probe)
    w = h = 96
    cam = OrbitCamera(azimuth=0.0, elevation=89.9, distance=30.0, target=(0, 0, 0), fov_y=40.0, max_elevation=89.9)
    behind, front = _project(cam, (-2.0, 0.0, 0.0), w, h), _project(cam, (2.0, 0.0, 0.0), w, h)
    view.render(cam, RenderSettings(sun_shadows=True), w, h)
    hdr = view.read_hdr()
    np.testing.assert_allclose(hdr[behind], hdr[front], rtol=1e-3)
    view.renderer.set_part_material("pane", Material("board", "diffuse"))
    view.render(cam, RenderSettings(sun_shadows=True), w, h)
    hdr = view.read_hdr()
    assert (hdr[behind] < 0.5 * hdr[front]).all()
    assert view.renderer.shadow_casters == ("pane",)  # the ground (lowest flat part) cannot cast


def test_a_raised_flat_part_still_casts(view, smooth_fn):
    """Only a flat part in the scene's lowest plane is left out of the depth pass: a flat
    canopy 2 m up shades the ground under it (offset by the sun, 45° towards +X)."""
    ground = quad("ground", (-10, 0, 10), (20, 0, 0), (0, 0, -20), Material("g", "diffuse", albedo=ALBEDO))
    canopy = quad("canopy", (-1, 2, 2), (2, 0, 0), (0, 0, -4), Material("c", "diffuse"))
    view.set_scene(Scene("canopy", [ground, canopy]))
    view.lighting.set_probe("sunny", _sunny_probe(smooth_fn))
    w = h = 96
    cam = OrbitCamera(azimuth=0.0, elevation=60.0, distance=30.0, target=(0, 0, 0), fov_y=40.0)
    view.render(cam, RenderSettings(sun_shadows=True), w, h)
    assert view.renderer.shadow_casters == ("canopy",)
    hdr = view.read_hdr()
    under, open_ground = _project(cam, (-2.5, 0.0, 0.0), w, h), _project(cam, (5.0, 0.0, 0.0), w, h)
    assert (hdr[under] < 0.5 * hdr[open_ground]).all()


def _wall_with_hole(name, origin, eu, ev, hole, material):
    """Four quads: the rectangle ``origin + s·eu + t·ev`` less the hole ``(s0, s1, t0, t1)``."""
    o, eu, ev = (np.asarray(a, np.float64) for a in (origin, eu, ev))
    s0, s1, t0, t1 = hole
    strips = [(0, 1, 0, t0), (0, 1, t1, 1), (0, s0, t0, t1), (s1, 1, t0, t1)]
    return [quad(f"{name}{k}", o + a * eu + c * ev, (b - a) * eu, (d - c) * ev, material)
            for k, (a, b, c, d) in enumerate(strips)]


def test_sun_does_not_pass_through_a_building_by_its_windows(view, smooth_fn):
    """A hollow 4 m building with a window in its sunlit wall and one lower in the opposite
    wall, the sun 10° up through both: the ground where that beam would land stays in the
    building's shadow (the windows of a shell cast like its walls — issue 12's repro showed
    lit stripes there), while a free-standing pane still casts nothing
    (test_glass_casts_no_shadow_until_it_is_made_opaque)."""
    from relightviewer.scene.model import Part

    e = np.radians(10.0)
    sun_dir = np.array([np.cos(e), np.sin(e), 0.0])
    wall_m, glass = Material("w", "diffuse", albedo=ALBEDO), Material("glass", "glass")
    front_hole, back_hole = (0.3125, 0.6875, 0.5, 0.875), (0.3125, 0.6875, 0.25, 0.625)
    walls = (_wall_with_hole("front", (2, 0, 2), (0, 0, -4), (0, 4, 0), front_hole, wall_m)
             + _wall_with_hole("back", (-2, 0, -2), (0, 0, 4), (0, 4, 0), back_hole, wall_m)
             + [quad("side0", (-2, 0, 2), (4, 0, 0), (0, 4, 0), wall_m),
                quad("side1", (2, 0, -2), (-4, 0, 0), (0, 4, 0), wall_m),
                quad("roof", (-2, 4, 2), (4, 0, 0), (0, 0, -4), wall_m)])
    offsets = np.cumsum([0] + [len(p.positions) for p in walls[:-1]])
    shell = Part("walls", np.concatenate([p.positions for p in walls]), np.concatenate([p.normals for p in walls]),
                 np.concatenate([p.uvs for p in walls]),
                 np.concatenate([p.indices + o for p, o in zip(walls, offsets, strict=True)]), wall_m)
    windows = [quad("window_front", (2, 2.0, 0.75), (0, 0, -1.5), (0, 1.5, 0), glass),
               quad("window_back", (-2, 1.0, -0.75), (0, 0, 1.5), (0, 1.5, 0), glass)]
    ground = quad("ground", (-30, 0, 30), (60, 0, 0), (0, 0, -60), Material("g", "diffuse", albedo=ALBEDO))
    view.set_scene(Scene("shell", [shell, *windows, ground]))
    view.lighting.set_probe("low sun", _sunny_probe(smooth_fn, sun_dir=sun_dir))
    w = h = 96
    cam = OrbitCamera(azimuth=0.0, elevation=89.9, distance=45.0, target=(-8, 0, 0), fov_y=40.0, max_elevation=89.9)
    view.render(cam, RenderSettings(sun_shadows=True), w, h)
    assert view.renderer.shadow_casters == ("walls", "window_front", "window_back")
    hdr = view.read_hdr()
    # the beam through both windows would land at x in [-16, -9.3], |z| < 0.75
    beam, beside = _project(cam, (-12.5, 0.0, 0.0), w, h), _project(cam, (-12.5, 0.0, 6.0), w, h)
    shade = _project(cam, (-8.0, 0.0, 1.5), w, h)   # behind the back wall, beside its window
    np.testing.assert_allclose(hdr[beam], hdr[shade], rtol=1e-3)
    assert (hdr[beam] < 0.8 * hdr[beside]).all(), (hdr[beam], hdr[beside])  # the sun's share: 44 % here
