"""The relief renderer: visibility over a height field, furnace test, analytic shadow lengths."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from relightviewer.synth.building import BuildingSpec, facade_layout, facades
from relightviewer.synth.sky import PreethamSky, SkyModel, solar_direction
from relightviewer.synth.textures import facade_pixel_grid
from relightviewer.synth.wallday import WallRenderer, march_visibility, relief_heightfield

SPEC = BuildingSpec()


@dataclass
class ConstantSky(SkyModel):
    """Radiance 1 in every direction (sky and ground), no sun: the white furnace."""

    def sky_radiance(self, directions):
        return np.ones(np.shape(directions))

    def radiance(self, directions):
        return np.ones(np.shape(directions))


@dataclass
class SunOnly(SkyModel):
    """Black sky, a sun of direct-normal irradiance 1 from ``sun``."""

    sun: np.ndarray = None

    def __post_init__(self):
        self.sun_direction = self.sun / np.linalg.norm(self.sun)
        self.sun_radiance = np.full(3, 1.0 / self.sun_solid_angle)

    def sky_radiance(self, directions):
        return np.zeros(np.shape(directions))

    def radiance(self, directions):
        return np.zeros(np.shape(directions))


def test_visibility_flat_and_behind():
    h = np.zeros((10, 12))
    assert march_visibility(h, 0.05, np.array([0.3, 0.4, 0.5])).all()
    assert not march_visibility(h, 0.05, np.array([0.3, 0.4, -0.5])).any()
    assert march_visibility(h, 0.05, np.array([0.0, 0.0, 1.0])).all()


def test_visibility_shadow_of_a_step_has_the_analytic_length():
    # A ledge of height 0.1 m above rows 0..9: light from above at 45° out of the wall casts a
    # shadow 0.1 m (= 10 px of 1 cm) long below it.
    h = np.zeros((60, 5))
    h[:10] = 0.1
    vis = march_visibility(h, 0.01, np.array([0.0, 1.0, 1.0]))
    shadow_rows = np.nonzero(~vis[:, 2])[0]
    assert shadow_rows.min() == 10 and abs(shadow_rows.max() - 19) <= 1


def test_furnace_flat_wall_gets_pi_and_recesses_less():
    f = facades(SPEC)[1]  # east: the small one
    r = WallRenderer(f, SPEC, pixel_size=0.1, sky_rows=12, cell_samples=4, max_distance=0.5)
    e = r.irradiance(ConstantSky())
    flat = r.height == 0
    far = flat.copy()
    # Pixels beyond the march distance (0.5 m) from any relief see the whole hemisphere: E = π.
    from scipy import ndimage

    far = ~ndimage.binary_dilation(r.height != 0, np.ones((3, 3)), iterations=6) & flat
    assert far.any()
    np.testing.assert_allclose(e[far], np.pi, rtol=1e-3)
    assert e.max() <= e[far].max() * (1 + 1e-12)


def _rect_view_factor(a: float, b: float, c: float) -> float:
    """View factor from a point to a parallel a×b rectangle at distance c above one corner."""
    x, y = a / c, b / c
    return (x / np.sqrt(1 + x * x) * np.arctan(y / np.sqrt(1 + x * x))
            + y / np.sqrt(1 + y * y) * np.arctan(x / np.sqrt(1 + y * y))) / (2 * np.pi)


def test_recess_centre_sees_the_opening_view_factor():
    f = facades(SPEC)[1]
    r = WallRenderer(f, SPEC, pixel_size=0.05, sky_rows=16, cell_samples=4, max_distance=2.0)
    e = r.irradiance(ConstantSky())[..., 0]
    lay = f.layout
    o = [o for o in lay.openings if o.kind == "window"][5]
    col = int((o.s0 + o.s1) / 2 / 0.05)
    row = int((lay.height - (o.t0 + o.t1) / 2) / 0.05)
    w, h, d = o.s1 - o.s0, o.t1 - o.t0, SPEC.reveal_depth
    expected = 4 * _rect_view_factor(w / 2, h / 2, d)  # ≈ 0.92 of the hemisphere
    assert e[row, col] / np.pi == pytest.approx(expected, abs=0.02)
    glass = r.height < 0
    assert np.all(e[glass] < np.pi) and np.all(e[glass] > 0.25 * np.pi)


def test_sill_shadow_length_matches_geometry():
    f = facades(SPEC)[0]  # south
    r = WallRenderer(f, SPEC, pixel_size=0.05, sun_supersample=1)
    # Sun straight south (in the facade's t-n plane), 40° above the horizon: the sill's shadow on
    # the wall below it is projection · tan(40°) tall.
    alt = np.radians(40.0)
    sun = np.array([0.0, np.sin(alt), np.cos(alt)])
    lay = facade_layout("long", SPEC)
    e = r.irradiance(SunOnly(sun=sun))
    s, t = facade_pixel_grid(lay, 0.05)
    s0, s1, sill_bottom, _sill_top = lay.sills(SPEC)[0]
    col = int(((s0 + s1) / 2) / 0.05)
    below = (t[:, col] < sill_bottom) & (t[:, col] > sill_bottom - 0.5)
    shadowed = below & (e[:, col, 1] < 1e-9)
    expected = SPEC.sill_projection * np.tan(alt)
    assert abs(shadowed.sum() * 0.05 - expected) <= 0.05 + 1e-9
    lit = r.height == 0
    np.testing.assert_allclose(e[lit & (e[..., 1] > 0)][:, 1], np.cos(alt), rtol=1e-9)


def test_render_is_albedo_times_irradiance_over_pi_and_deterministic():
    f = facades(SPEC)[1]
    r = WallRenderer(f, SPEC, pixel_size=0.1, sky_rows=8, cell_samples=3)
    sky = PreethamSky(sun=solar_direction(9.0))
    img = r.render(sky)
    np.testing.assert_allclose(img, r.albedo * r.irradiance(sky) / np.pi, rtol=1e-6)
    np.testing.assert_array_equal(img, WallRenderer(f, SPEC, pixel_size=0.1, sky_rows=8, cell_samples=3).render(sky))
    # East wall at 9:00 is sunlit; at 15:00 (sun in the west) it gets sky light only.
    pm = r.render(PreethamSky(sun=solar_direction(15.0)))
    assert np.median(img[..., 1]) > 3 * np.median(pm[..., 1])
    assert img.dtype == np.float32 and np.all(np.isfinite(img)) and img.min() > 0


def test_albedo_shape_is_checked():
    from relightviewer.errors import InputError

    with pytest.raises(InputError, match="albedo shape"):
        WallRenderer(facades(SPEC)[1], SPEC, pixel_size=0.1, albedo=np.ones((3, 3, 3), np.float32))


def test_heightfield_levels_and_areas():
    f = facades(SPEC)[0]
    h = relief_heightfield(f, SPEC, 0.05)
    assert set(np.unique(h)) == {-SPEC.reveal_depth, 0.0, SPEC.sill_projection}
    lay = f.layout
    recess = sum((o.s1 - o.s0) * (o.t1 - o.t0) for o in lay.openings)
    assert np.mean(h < 0) * lay.length * lay.height == pytest.approx(recess, rel=0.03)


def test_tree_transmittance_chords():
    from relightviewer.synth.wallday import tree_transmittance

    trees = np.array([[0.0, 5.0, 10.0, 2.0]])
    d = np.array([0.0, 0.0, 1.0])
    pts = np.array([[0.0, 5.0, 0.0], [0.0, 7.5, 0.0], [0.0, 5.0, 20.0], [0.0, 6.0, 0.0]])
    t = tree_transmittance(pts, d, trees, 0.5)
    np.testing.assert_allclose(t[:3], [np.exp(-0.5 * 4.0), 1.0, 1.0])
    np.testing.assert_allclose(t[3], np.exp(-0.5 * 2 * np.sqrt(3.0)))


def test_site_trees_shadow_the_wall_and_move():
    from relightviewer.synth.textures import site_trees

    f = facades(SPEC)[0]
    trees = site_trees(SPEC)
    r = WallRenderer(f, SPEC, pixel_size=0.1, sky_rows=8, cell_samples=2, trees=trees)
    bare = WallRenderer(f, SPEC, pixel_size=0.1, sky_rows=8, cell_samples=2)
    shade = {}
    for h in (9.0, 15.0):
        sky = PreethamSky(sun=solar_direction(h))
        ratio = r.irradiance(sky)[..., 1] / bare.irradiance(sky)[..., 1]
        assert ratio.max() <= 1.0 + 1e-12
        shade[h] = ratio < 0.5
        assert 0.005 < shade[h].mean() < 0.2
        rows = np.nonzero(shade[h].any(axis=1))[0]
        assert rows.min() > r.shape[0] // 3  # trees are lower than the building
    assert (shade[9.0] & shade[15.0]).sum() < 0.5 * shade[9.0].sum()  # the shadows move


def test_perspective_photo_rectifies_back():
    from relightviewer.errors import InputError
    from relightviewer.intrinsic import rectify
    from relightviewer.synth.wallday import perspective_photo

    f = facades(SPEC)[1]  # east facade, 12 x 12.6 m
    h, w = 126, 120
    yy, xx = np.mgrid[0:h, 0:w]
    image = np.stack([1 + 0.5 * np.sin(xx / 9.0), 1 + 0.5 * np.cos(yy / 7.0), 1 + 0.002 * xx * yy], axis=-1)
    cam = f.to_world(3.0, 1.7, 25.0)
    photo, corners = perspective_photo(image, f, 0.1, cam, size=(320, 240), fov_deg=50)
    assert photo.shape == (240, 320, 3)
    assert np.all((corners > 0) & (corners < [320, 240]))
    back = rectify(photo, corners, (w, h))
    rel = (np.abs(back - image) / image)[1:-1, 1:-1]  # the outermost texels mix with the background
    assert np.median(rel) < 0.002 and np.percentile(rel, 99) < 0.02
    with pytest.raises(InputError, match="in front"):
        perspective_photo(image, f, 0.1, f.to_world(3.0, 1.7, -5.0))
