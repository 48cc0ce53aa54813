"""Ray/RANSAC rim detection (relightviewer.probe.fisheye_circle): cropped circles, flare, confidence."""

import math

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.probe.fisheye import FisheyeLens, detect_dual_circles, render_fisheye
from relightviewer.probe.fisheye_circle import detect_circle_rays, fit_circle_robust, rim_edges


def _sky(h=32):
    """A smooth lat-long probe with texture, values 0.2 to 1.4."""
    i, j = np.mgrid[0:h, 0 : 2 * h].astype(np.float64)
    v = 0.8 + 0.6 * np.sin(i / h * 7.0) * np.cos(j / h * 5.0)
    return np.repeat(v[..., None], 3, axis=-1).astype(np.float32)


def test_robust_fit_ignores_outliers():
    rng = np.random.default_rng(3)
    t = rng.uniform(0, 2 * np.pi, 300)
    rr = np.full(t.size, 80.0)
    rr[:90] += rng.uniform(5, 60, 90)  # 30 % gross outliers (flare edges further out)
    x, y = 100.3 + rr * np.cos(t), 90.7 + rr * np.sin(t)
    cx, cy, r, res = fit_circle_robust(x, y, tol=1.0)
    assert abs(cx - 100.3) < 1e-6 and abs(cy - 90.7) < 1e-6 and abs(r - 80.0) < 1e-6
    assert (np.abs(res) < 1.0).sum() == 210
    with pytest.raises(InputError):
        fit_circle_robust(x[:2], y[:2], 1.0)


def test_cropped_circle_with_flare_outside():
    """A circle running past the top and bottom of the frame, a bright flare blob outside it and
    a dark object touching the rim: the rim is still found to a fraction of a pixel."""
    lens = FisheyeLens(160.4, 118.6, 131.2, 200.0)
    img = render_fisheye(_sky(), "latlong", lens, 320, 236)
    yy, xx = np.mgrid[0:236, 0:320]
    r = np.hypot(xx - lens.cx, yy - lens.cy)
    img[(np.hypot(xx - 300, yy - 20) < 30) & (r > lens.radius + 3)] = 0.9  # flare in a corner
    img[(np.abs(xx - 60) < 12) & (yy > 160)] *= 0.02  # a black shirt at the rim
    fit = detect_circle_rays(img)
    assert fit.confident, fit.describe()
    assert math.hypot(fit.cx - lens.cx, fit.cy - lens.cy) < 0.3 and abs(fit.radius - lens.radius) < 0.3
    assert 0.3 < fit.coverage < 0.95  # the cropped top and bottom are not seen
    # the row/column bounding box of this frame is 236 high: a threshold box would say r ≈ 118
    ang, rad = rim_edges(img.mean(-1), (160.0, 118.0))
    up = np.abs(np.degrees(ang) - 90.0) < 10.0
    assert np.isnan(rad[up]).all()  # rays ending bright at the frame edge are rejected


def test_dual_frame_of_cropped_circles_and_fallback():
    a = FisheyeLens(128.2, 122.0, 134.0, 200.0)
    b = FisheyeLens(127.5, 119.3, 133.0, 200.0)
    frame = np.concatenate(
        [render_fisheye(_sky(), "latlong", a, 256, 240), render_fisheye(_sky(), "latlong", b, 256, 240)], axis=1
    )
    (c1, c2), sources, fits = detect_dual_circles(frame, with_fits=True)
    assert sources == ("detected", "detected")
    assert math.hypot(c1[0] - a.cx, c1[1] - a.cy) < 0.4 and abs(c1[2] - a.radius) < 0.4
    assert math.hypot(c2[0] - (b.cx + 256), c2[1] - b.cy) < 0.4 and abs(c2[2] - b.radius) < 0.4
    # a frame with no dark outside at all: no rim, the nominal circles are taken
    flat = np.full((120, 240, 3), 0.5, np.float32)
    (n1, n2), sources = detect_dual_circles(flat)
    assert sources == ("nominal", "nominal") and n1 == (59.5, 59.5, 60.0)
    with pytest.raises(InputError, match="black.png"):
        detect_circle_rays(np.zeros((64, 64, 3), np.float32), name="black.png")


def test_stitch_fills_directions_outside_both_usable_circles():
    """A back lens turned 8° (and a 2° blend band) leaves a sliver on one side that neither lens covers inside its rim
    margin: it is filled from the lens rims, not left black."""
    from relightviewer.probe.convert import sample_probe
    from relightviewer.probe.fisheye import BACK_BASE, _latlong_dirs, stitch_fisheyes

    sky = _sky()
    front = FisheyeLens(95.5, 95.5, 94.0, 194.0)
    back = FisheyeLens(95.5, 95.5, 94.0, 194.0, rotation=BACK_BASE).rotated(8.0, 0.0, 0.0)
    fi = render_fisheye(sky, "latlong", front, 192)
    bi = render_fisheye(sky, "latlong", back, 192)
    out, rep = stitch_fisheyes(fi, bi, front, back, 64, band=2.0, refine=False, equalise=False, rim_margin=2.0)
    assert rep.filled_fraction > 0.0
    assert out.max(axis=-1).min() > 0.1  # no black hole
    truth = sample_probe(sky, "latlong", _latlong_dirs(64, np.float64).reshape(-1, 3)).reshape(out.shape)
    rel = np.abs(out - truth).mean(-1) / truth.mean(-1)
    assert np.median(rel) < 0.02 and np.percentile(rel, 99.5) < 0.15
