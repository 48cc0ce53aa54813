"""Sun-shadow bias: a box on a ground plane against its analytic shadow, sun 3°–90° up.

A 2 m box stands on a 100 m ground, lit by a probe that is black but for a sun (a 1°-radius
disc), so the frame with shadows on divided by the frame without is the sun's visibility ``v``
per pixel (the sky's share is 10⁻³ of the sun's).  Every pixel is classified analytically by
casting its camera ray against the box and the ground, then the hit point's ray towards the
sun (the direction the renderer used, ``view.frame.sun.direction``) against the box: ground in
the shadow, lit ground, a face of the box turned to the sun (lit: a convex box cannot shadow its
own sunlit faces, and the ground is below them), a face turned away (no sun term, ignored).

Misclassified pixels — ``v > 0.5`` where the analytic shadow is, ``v < 0.5`` where it is not —
are counted outside a 2-pixel band around every analytic edge (shadow boundary, silhouette,
box edge): within it a pixel straddles the edge, and the shadow map's texel, stretched on the
ground by 1/sin(elevation), is asserted to be under one pixel there, so 2 pixels hold the
filter's half-width too.  Physics gives 0; the tolerance is 0.5 % of each class:

* **acne**: lit pixels inside the shadow on the ground, shadowed pixels on the sunlit faces
  (the top face is lit at grazing incidence at a low sun, where acne is worst);
* **peter-panning**: lit ground in the shadow within 2–8 pixels of the box's foot (the light
  leaking under an object whose shadow the depth bias has pushed away);
* **false shadow**: shadowed pixels on ground the box cannot shade.

The ground is either its own flat part in the scene's lowest plane (left out of the depth
pass: :func:`relightviewer.render.shadows.shadow_casters`) or one mesh with the box (a model on
its own ground: the ground then casts into the map and shadows itself at grazing incidence —
the case that shows acne).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from relightviewer.probe.layouts import latlong_directions
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.scene import Material, Part, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl

BOX_LO = np.array([-1.0, 0.0, -1.0])
BOX_HI = np.array([1.0, 2.0, 1.0])
GROUND_HALF = 50.0
SUN_AZIMUTH = 35.0          # degrees, measured like OrbitCamera.azimuth (from +Z towards +X)
SUN_RADIUS = np.radians(1.0)
SKY = 1e-3
W = H = 256
BAND = 2                    # pixels either side of an analytic edge
TOLERANCE = 0.005           # misclassified share of each class outside the band
MISS = 0.25                 # a pixel is misclassified when its visibility is this far from 0 or 1

_GROUND_LIT, _GROUND_SHADOW = 1, 2
_FACES = (  # (outward normal, origin corner picker, edge u, edge v): box faces, bottom omitted
    ((1, 0, 0), (1, 0, 1), (0, 0, -1), (0, 1, 0)),
    ((-1, 0, 0), (0, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((0, 0, 1), (0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0)),
    ((0, 1, 0), (0, 1, 1), (1, 0, 0), (0, 0, -1)),
)


def _sun_direction(elevation_deg: float) -> np.ndarray:
    e, a = np.radians(elevation_deg), np.radians(SUN_AZIMUTH)
    return np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])


def _sun_probe(sun_dir: np.ndarray, height: int = 256) -> np.ndarray:
    d = latlong_directions(height)
    probe = np.full(d.shape, SKY, dtype=np.float32)
    probe[(d @ sun_dir) >= np.cos(SUN_RADIUS)] = 2.0e4
    return probe


def _box_parts(material: Material) -> list[Part]:
    size = BOX_HI - BOX_LO
    parts = []
    for k, (_, corner, eu, ev) in enumerate(_FACES):
        origin = BOX_LO + np.asarray(corner) * size
        parts.append(quad(f"face{k}", origin, np.asarray(eu) * size, np.asarray(ev) * size, material))
    return parts


def _merge(name: str, parts: list[Part], material: Material) -> Part:
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    return Part(name, np.concatenate([p.positions for p in parts]), np.concatenate([p.normals for p in parts]),
                np.concatenate([p.uvs for p in parts]),
                np.concatenate([p.indices + o for p, o in zip(parts, offsets, strict=True)]), material)


def _scene(ground_casts: bool) -> Scene:
    m = Material("white", "diffuse", albedo=(0.8, 0.8, 0.8))
    g = GROUND_HALF
    ground = quad("ground", (-g, 0.0, g), (2 * g, 0.0, 0.0), (0.0, 0.0, -2 * g), m, focus=False)
    box = _merge("box", _box_parts(m), m)
    if ground_casts:
        one = _merge("box on its ground", [box, ground], m)
        one.focus = True
        return Scene("box on its ground", [one])
    return Scene("box on a ground plane", [box, ground])


def _slab(o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit distances of rays ``o + t d`` through the box (``t0 > t1``: a miss)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        a, b = (BOX_LO - o) * inv, (BOX_HI - o) * inv
    lo, hi = np.nan_to_num(np.minimum(a, b), nan=-np.inf), np.nan_to_num(np.maximum(a, b), nan=np.inf)
    return lo.max(axis=-1), hi.min(axis=-1)


def _labels(cam: OrbitCamera, sun: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Analytic class per pixel (0 sky, 1 lit ground, 2 shadowed ground, 3 + k box face k) and
    whether the class is lit by the sun (box faces: their normal turned to the sun)."""
    eye = cam.eye()
    d = cam.pixel_directions(W, H)
    t0, t1 = _slab(eye, d)
    hits_box = (t0 <= t1) & (t1 > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.where(d[..., 1] < 0, -eye[1] / d[..., 1], np.inf)
    p = eye + tg[..., None] * d
    on_ground = np.isfinite(tg) & (np.abs(p[..., 0]) < GROUND_HALF) & (np.abs(p[..., 2]) < GROUND_HALF)
    s0, s1 = _slab(p + 1e-9 * sun, np.broadcast_to(sun, p.shape))
    shadow = (s0 <= s1) & (s1 > 0)
    labels = np.where(on_ground, np.where(shadow, _GROUND_SHADOW, _GROUND_LIT), 0)
    q = eye + t0[..., None] * d
    size = BOX_HI - BOX_LO
    lit = labels == _GROUND_LIT
    for k, (normal, corner, _, _) in enumerate(_FACES):
        n = np.asarray(normal, np.float64)
        plane = float((BOX_LO + np.asarray(corner) * size) @ n)
        face = hits_box & (np.abs(q @ n - plane) < 1e-6 * float(size.max()) + 1e-9)
        labels = np.where(face, 3 + k, labels)
        if float(n @ sun) > 0:
            lit |= face
    return labels, lit


def _cameras(sun: np.ndarray) -> tuple[OrbitCamera, OrbitCamera]:
    """From above on the shadow side, one sunlit face and the top in view: one camera framing
    the box and its whole shadow, one framing the box and 1.5 m around it (the foot, the faces)."""
    flat = np.array([sun[0], 0.0, sun[2]])
    length = BOX_HI[1] / max(np.tan(np.arcsin(sun[1])), 1e-6)
    tip = (BOX_LO + BOX_HI) * np.array([0.5, 0.0, 0.5]) - flat / max(np.linalg.norm(flat), 1e-9) * length
    cams = []
    for lo, hi, zoom in ((np.minimum(BOX_LO, tip - 1.0), np.maximum(BOX_HI, tip + 1.0), 0.8),
                         (BOX_LO - 1.5, BOX_HI + 1.5, 0.7)):
        cam = OrbitCamera(fov_y=40.0, max_elevation=89.9)
        cam.frame(lo, hi, azimuth=SUN_AZIMUTH + 120.0, elevation=55.0)
        cam.distance *= zoom
        cams.append(cam)
    return cams[0], cams[1]


def shadow_errors(view, elevation: float, ground_casts: bool, settings: RenderSettings | None = None) -> dict:
    """Render the box at ``elevation`` through both cameras and return the misclassified share
    of each class outside the band (``acne_ground``, ``acne_box``, ``peter_pan``,
    ``false_shadow``), their pixel counts (``*_pixels``) and the ground footprint of one
    shadow-map texel along the sun at the shadow's far end, in pixels of the wide view
    (``texel_px``)."""
    settings = settings or RenderSettings()
    sun_true = _sun_direction(elevation)
    view.set_scene(_scene(ground_casts))
    view.lighting.set_probe("sun", _sun_probe(sun_true))
    wrong, count = {}, {}
    for cam in _cameras(sun_true):
        view.render(cam, settings.copy(sun_shadows=False), W, H)
        off = view.read_hdr().astype(np.float64).sum(axis=-1)
        view.render(cam, settings.copy(sun_shadows=True), W, H)
        assert view.last_lighting["shadows"] is True
        on = view.read_hdr().astype(np.float64).sum(axis=-1)
        sun = np.asarray(view.frame.sun.direction, np.float64)
        assert np.degrees(np.arccos(np.clip(sun @ sun_true, -1, 1))) < 0.5  # the detected sun is the sun
        labels, lit = _labels(cam, sun)
        vis = np.where(off > 0, on / np.maximum(off, 1e-30), 1.0)
        band = ndimage.maximum_filter(labels, size=2 * BAND + 1) != ndimage.minimum_filter(labels, size=2 * BAND + 1)
        inner = ~band
        box = labels >= 3
        foot = (ndimage.distance_transform_edt(~box) <= 8.0) & (labels == _GROUND_SHADOW) & inner
        classes = {
            "acne_ground": ((labels == _GROUND_SHADOW) & inner, vis > MISS),
            "acne_box": (box & lit & inner, vis < 1.0 - MISS),
            "peter_pan": (foot, vis > MISS),
            "false_shadow": ((labels == _GROUND_LIT) & inner, vis < 1.0 - MISS),
        }
        for name, (where, bad) in classes.items():
            wrong[name] = wrong.get(name, 0) + int((where & bad).sum())
            count[name] = count.get(name, 0) + int(where.sum())
        if "texel_px" not in wrong:  # the wide view
            length = BOX_HI[1] / np.tan(np.arcsin(sun[1]))
            tip = -np.array([sun[0], 0.0, sun[2]]) / np.hypot(sun[0], sun[2]) * length
            metres_per_px = np.linalg.norm(cam.eye() - tip) * 2 * np.tan(np.radians(cam.fov_y) / 2) / H
            wrong["texel_px"] = float(view.renderer._shadow_proj.texel_world / sun[1] / metres_per_px)
    out = {"texel_px": wrong.pop("texel_px")}
    for name in wrong:
        out[name] = wrong[name] / max(count[name], 1)
        out[name + "_pixels"] = count[name]
    return out


def _check(e: dict, shadow_pixels: int = 2000) -> None:
    # every class is well represented, and the shadow map resolves the edge within the band
    assert e["acne_ground_pixels"] >= shadow_pixels, e
    assert e["acne_box_pixels"] > 2000 and e["false_shadow_pixels"] > 2000, e
    assert e["texel_px"] < 1.0, e
    for name in ("acne_ground", "acne_box", "peter_pan", "false_shadow"):
        assert e[name] <= TOLERANCE, (name, e)


ELEVATIONS = [5.0, 10.0, 30.0, 60.0]


@pytest.mark.parametrize("ground_casts", [False, True], ids=["ground-plane", "one-mesh"])
@pytest.mark.parametrize("elevation", ELEVATIONS)
def test_box_shadow_matches_the_analytic_shadow(view, elevation, ground_casts):
    """Default settings (2048² map, one 2×2 tap).  Before issue 12 the one-mesh case failed
    (the map spread over the 100 m ground: 5–7 % of the shadow lit at 5°–30°, its far end cut
    short by the normal offset)."""
    e = shadow_errors(view, elevation, ground_casts)
    assert e["peter_pan_pixels"] > 100, e
    _check(e)


@pytest.mark.slow
@pytest.mark.parametrize("elevation", [3.0, 85.0, 90.0])
def test_extreme_elevations(view, elevation):
    """The ends of the 3°–90° range, the box on its own ground (at 90° the shadow is the box's
    footprint, hidden: the foot must show no false shadow)."""
    e = shadow_errors(view, elevation, True)
    _check(e, shadow_pixels=2000 if elevation < 80 else 0)  # a high sun's shadow is a sliver


@pytest.mark.slow
@pytest.mark.parametrize("elevation, ground_casts, softness, size", [
    (5.0, True, 0.0, 2048), (60.0, True, 0.0, 2048), (5.0, True, 8.0, 2048), (60.0, True, 8.0, 2048),
    (5.0, True, 16.0, 2048), (60.0, True, 16.0, 2048), (5.0, True, 1.0, 512), (60.0, True, 1.0, 512),
    (5.0, False, 8.0, 2048), (30.0, False, 8.0, 2048),
])
def test_filters_and_map_sizes(view, elevation, ground_casts, softness, size):
    """The normal offset grows with the filter's reach: before issue 12 four taps 4 texels out
    (softness 8) left 19 % (5°) and 52 % (30°) of the sunlit faces shadowed (acne) on the
    ground-plane scene, and the 512² map lit 15 % (5°) and 41 % (60°) of the one-mesh shadow."""
    e = shadow_errors(view, elevation, ground_casts, RenderSettings(shadow_softness=softness, shadow_map_size=size))
    _check(e)


def test_caster_bounds_leave_out_the_ground_of_a_one_mesh_model():
    """GL-free: the footprint is fitted to what can cast — the box, not the 100 m floor of the
    same mesh — so the map's texel is that of the box alone (50× finer here)."""
    from relightviewer.render.shadows import caster_bounds, fit_sun_projection

    scene = _scene(ground_casts=True)
    lo, hi = caster_bounds(scene.parts, (0,), scene.bounds())
    np.testing.assert_allclose(lo, BOX_LO)
    np.testing.assert_allclose(hi, BOX_HI)
    sun = _sun_direction(30.0)
    tight = fit_sun_projection(sun, scene.bounds(), (lo, hi), 2048)
    loose = fit_sun_projection(sun, scene.bounds(), scene.bounds(), 2048)
    assert loose.texel_world > 30 * tight.texel_world
    # every box corner maps into the map, with the depth range covering the whole scene
    from relightviewer.render.shadows import box_corners

    for corners in (box_corners(BOX_LO, BOX_HI), box_corners(*scene.bounds())):
        q = np.c_[corners, np.ones(8)] @ tight.texture_matrix.T.astype(np.float64)
        assert ((q[:, 2] > 0) & (q[:, 2] < 1)).all()
    q = np.c_[box_corners(BOX_LO, BOX_HI), np.ones(8)] @ tight.texture_matrix.T.astype(np.float64)
    assert ((q[:, :2] >= 0) & (q[:, :2] <= 1)).all()
    # a flat ground alone casts nothing
    ground = quad("g", (-5, 0, 5), (10, 0, 0), (0, 0, -10), Material("g", "diffuse"))
    assert caster_bounds([ground], (0,), ground.bounds()) is None


def test_normal_offset_covers_the_filter_reach():
    """GL-free: the offset's slope term plus the polygon offset's cover the texel centres the
    filter reads (√2 (1 + r) texels), for one tap (softness ≤ 1) and four taps alike."""
    from relightviewer.render.shadows import shadow_bias, single_tap

    assert single_tap(0.0) and single_tap(1.0) and not single_tap(1.5)
    previous = 0.0
    for softness in (0.0, 1.0, 2.0, 4.0, 8.0, 16.0):
        b = shadow_bias(softness)
        r = 0.0 if single_tap(softness) else softness / 2
        factor, units = b.polygon_offset
        a, const = b.normal_offset
        assert a + factor / np.sqrt(2.0) >= np.sqrt(2.0) * (1.0 + r) and const > 0 and units > 0
        assert a >= previous
        previous = a
