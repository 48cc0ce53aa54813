"""Fisheye stitching: lens models, circle detection, synthetic fisheyes rendered from a known
probe (error outside and inside the blend band), refinement, colour equalisation, dual frames,
HDR exposure sets, the Gear 360 frame and the `probe stitch` CLI."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from relightviewer.cli import main
from relightviewer.errors import InputError
from relightviewer.imageio import read_image, write_image
from relightviewer.probe import layouts as L
from relightviewer.probe.convert import convert_probe
from relightviewer.probe.fisheye import (
    BACK_BASE,
    FisheyeLens,
    detect_circle,
    detect_dual_circles,
    fisheye_pixels,
    lens_angle,
    lens_radius,
    render_fisheye,
    stitch_dual_fisheye,
    stitch_fisheyes,
)
from relightviewer.probe.fisheye_hdr import merge_fisheye_exposures

N = 384  # fisheye image side
H = 96  # probe height


@pytest.fixture(scope="module")
def probe(shared_data):
    """A real sky (forest_slope) at 96 × 192, slightly blurred so that resampling twice is fair."""
    ll = read_image(shared_data / "probes" / "forest_slope_1k.hdr")
    return gaussian_filter(convert_probe(ll, "latlong", "latlong", H), (0.7, 0.7, 0)).astype(np.float32)


def _lenses(model="equidistant", fov=194.0):
    front = FisheyeLens(191.3, 192.8, 180.0, fov, model)
    back = FisheyeLens(192.6, 190.2, 178.5, fov, model, BACK_BASE)
    return front, back


def _band_mask(height, lens_front, band_deg):
    d = L.latlong_directions(height)
    _, _, th = fisheye_pixels(d, lens_front)
    return np.abs(np.degrees(th) - 90.0) <= band_deg / 2


@pytest.mark.parametrize("model", ["equidistant", "equisolid"])
def test_lens_models(model):
    theta = np.linspace(0, math.radians(97), 50)
    r = lens_radius(theta, model, 194.0, 600.0)
    assert r[-1] == pytest.approx(600.0)
    assert np.all(np.diff(r) > 0)
    assert np.allclose(lens_angle(r, model, 194.0, 600.0), theta)


def test_lens_orientation_conventions():
    front, back = _lenses()
    x, y, th = fisheye_pixels(np.array([[0, 0, -1.0], [1, 0, 0], [0, 1, 0]]), front)
    assert (x[0], y[0], th[0]) == pytest.approx((front.cx, front.cy, 0.0))
    assert x[1] > front.cx and y[1] == pytest.approx(front.cy)  # +X is image right
    assert y[2] < front.cy and x[2] == pytest.approx(front.cx)  # +Y is image up
    x, y, th = fisheye_pixels(np.array([[0, 0, 1.0], [-1, 0, 0], [0, 1, 0]]), back)
    assert (x[0], y[0]) == pytest.approx((back.cx, back.cy))
    assert x[1] > back.cx  # the back lens's right is -X
    assert y[2] < back.cy
    with pytest.raises(InputError):
        FisheyeLens(0, 0, 10, model="stereographic")


def test_detect_circle_subpixel(probe):
    front, back = _lenses()
    img = render_fisheye(probe, "latlong", front, N)
    cx, cy, r = detect_circle(img)
    assert abs(cx - front.cx) < 0.2 and abs(cy - front.cy) < 0.2 and abs(r - front.radius) < 0.3
    with pytest.raises(InputError):
        detect_circle(np.zeros((64, 64, 3), np.float32), name="black.png")


def _errors(out, probe, band_mask):
    rel = np.abs(out - probe).mean(-1) / probe.mean(-1)
    return float(np.median(rel[~band_mask])), float(np.median(rel[band_mask]))


def test_stitch_synthetic_exact_lenses(probe):
    front, back = _lenses()
    fi = render_fisheye(probe, "latlong", front, N)
    bi = render_fisheye(probe, "latlong", back, N)
    out, rep = stitch_fisheyes(fi, bi, front, back, H, refine=False, equalise=False)
    assert out.shape == (H, 2 * H, 3) and out.dtype == np.float32
    outside, inside = _errors(out, probe, _band_mask(H, front, rep.band_deg))
    print(f"exact lenses: median relative error outside band {outside:.4f}, inside {inside:.4f}")
    assert outside < 0.03 and inside < 0.03
    # a hard seam (no band) is no better inside the band than the feathered one
    hard, _ = stitch_fisheyes(fi, bi, front, back, H, refine=False, equalise=False, band=0)
    assert _errors(hard, probe, _band_mask(H, front, rep.band_deg))[1] >= inside - 1e-3


@pytest.mark.slow  # 1.0-1.3 s on the 2-core VM (2026-12-21)
def test_stitch_synthetic_detects_refines_and_equalises(probe):
    front, back = _lenses()
    true_back = back.rotated(1.2, -0.8, 0.5)
    fi = render_fisheye(probe, "latlong", front, N)
    bi = render_fisheye(probe, "latlong", true_back, N) * np.float32([1.12, 1.0, 0.88])  # white balance
    out, rep = stitch_fisheyes(fi, bi, height=H)
    assert rep.circle_sources == ("detected", "detected")
    assert np.allclose(rep.correction, (1.2, -0.8, 0.5), atol=0.2), rep.summary()
    assert rep.residual_after < 0.5 * rep.residual_before
    # gains split the 12 % / -12 % difference evenly between the lenses
    ratio = np.array(rep.gains_back) / np.array(rep.gains_front)
    assert np.allclose(ratio, [1 / 1.12, 1.0, 1 / 0.88], rtol=0.03)
    # compare with the probe up to the overall colour level the equalisation chose
    scale = np.median(out / probe, axis=(0, 1))
    outside, inside = _errors(out / scale, probe, _band_mask(H, front, rep.band_deg))
    print(f"refined: median relative error outside band {outside:.4f}, inside {inside:.4f}; {rep.summary()}")
    assert outside < 0.04 and inside < 0.05
    # without refinement the seam is visibly worse
    unref, rep0 = stitch_fisheyes(fi, bi, height=H, refine=False)
    assert _errors(unref / scale, probe, _band_mask(H, front, rep.band_deg))[1] > inside


def test_equisolid_smooth_field():
    d = L.latlong_directions(64)
    smooth = (1.5 + 0.5 * d[..., 1:2] + 0.2 * d[..., 0:1] * np.array([1.0, 0.5, -0.5])).astype(np.float32)
    front, back = _lenses("equisolid", 190.0)
    fi = render_fisheye(smooth, "latlong", front, N)
    bi = render_fisheye(smooth, "latlong", back, N)
    out, rep = stitch_fisheyes(fi, bi, front, back, 64, refine=False, equalise=False)
    assert np.abs(out / smooth - 1).max() < 0.01


def test_dual_frame_matches_separate_images(probe):
    front, back = _lenses()
    fi = render_fisheye(probe, "latlong", front, N)
    bi = render_fisheye(probe, "latlong", back, N)
    frame = np.concatenate([fi, bi], axis=1)
    out_dual, rep = stitch_dual_fisheye(frame, H, refine=False)
    out_sep, _ = stitch_fisheyes(fi, bi, height=H, refine=False)
    assert rep.circle_sources == ("detected", "detected")
    assert np.allclose(out_dual, out_sep, rtol=1e-4, atol=1e-5)
    (c1, c2), sources = detect_dual_circles(frame)
    assert sources == ("detected", "detected")
    assert abs(c2[0] - (back.cx + N)) < 0.3 and abs(c1[2] - front.radius) < 0.3


def test_white_furnace_stitch():
    """Two evenly lit fisheyes stitch to a constant probe: no seam, no holes, no vignette."""
    front, back = _lenses()
    ones = np.ones((H, 2 * H, 3), np.float32)
    fi = render_fisheye(ones, "latlong", front, N)
    bi = render_fisheye(ones, "latlong", back, N)
    out, rep = stitch_fisheyes(fi, bi, front, back, H, refine=False)
    assert np.allclose(out, 1.0, atol=1e-5)
    assert np.allclose(rep.gains_front, 1.0) and rep.residual_before < 1e-4


def test_fov_below_180_is_refused():
    img = np.ones((64, 64, 3), np.float32)
    lens = FisheyeLens(31.5, 31.5, 30, 170.0)
    with pytest.raises(InputError, match="hemisphere"):
        stitch_fisheyes(img, img, lens, FisheyeLens(31.5, 31.5, 30, 170.0, rotation=BACK_BASE))


def _gamma_codes(radiance, t):
    return np.clip(np.round(255 * np.clip(radiance * t, 0, 1) ** (1 / 2.2)), 0, 255).astype(np.uint8)


def test_hdr_exposure_sets_merge_per_lens_then_stitch(probe):
    front, back = _lenses()
    fi = render_fisheye(probe, "latlong", front, N)
    bi = render_fisheye(probe, "latlong", back, N)
    key = float(np.median(fi[fi > 0]))
    times = [0.5 / key * 2.0**k for k in (2, 0, -2, -4, -6)]
    fronts = [_gamma_codes(fi, t) for t in times]
    backs = [_gamma_codes(bi, t) for t in times]
    mf, mb, res = merge_fisheye_exposures(fronts, backs, times)
    inside = fi.mean(-1) > 0.05 * key
    scale = np.median(mf[inside] / fi[inside])
    assert np.median(np.abs(mf[inside] / scale / fi[inside] - 1)) < 0.05
    assert np.median(np.abs(mb[bi.mean(-1) > 0.05 * key] / scale / bi[bi.mean(-1) > 0.05 * key] - 1)) < 0.05
    out, rep = stitch_fisheyes(mf, mb, front, back, H, refine=False)
    assert np.median(np.abs(out / scale / probe - 1)) < 0.06
    with pytest.raises(InputError):
        merge_fisheye_exposures(fronts, backs[:-1], times)


@pytest.mark.slow  # a 2560x1280 frame: 4-9 s
def test_gear360_frame(shared_data):
    frame = read_image(shared_data / "fisheye" / "gear360" / "extract.png")
    (c1, c2), sources, fits = detect_dual_circles(frame, with_fits=True)
    assert sources == ("detected", "detected"), [f.describe() for f in fits if f is not None]
    # The rim (outer edge of the bright ring the lens throws round its picture), checked by eye on
    # an overlay: left (635.7, 647.9) r 677.6, right (1913.7, 642.0) r 679.7.  The README's
    # "(634, 633) r≈630, (1920, 636) r≈634" is the threshold bounding box of circles that run
    # past the frame (its red circle cuts through the photographer's shirt), so it is not used.
    assert math.hypot(c1[0] - 635.7, c1[1] - 647.9) < 3 and abs(c1[2] - 677.6) < 3
    assert math.hypot(c2[0] - 1913.7, c2[1] - 642.0) < 3 and abs(c2[2] - 679.7) < 3
    # the same circles from linear radiance at any scale (an HDR merge of dual frames)
    from relightviewer.intrinsic.linearize import srgb_to_linear

    (l1, l2), lsrc = detect_dual_circles(37.0 * srgb_to_linear(frame))
    assert lsrc == ("detected", "detected")
    assert max(abs(a - b) for a, b in zip(l1 + l2, c1 + c2)) < 0.5
    # independent check: just outside the fitted circle it is mostly dark (flare aside), inside not
    lum = frame.mean(axis=-1)
    for (cx, cy, r) in (c1, c2):
        t = np.radians(np.arange(0, 360, 0.5))
        for dr, dark in ((10.0, True), (-30.0, False)):
            x, y = cx + (r + dr) * np.cos(t), cy - (r + dr) * np.sin(t)
            ok = (x >= 0) & (x < frame.shape[1]) & (y >= 0) & (y < frame.shape[0])
            v = np.percentile(lum[y[ok].astype(int), x[ok].astype(int)], 25 if dark else 50)
            assert (v < 0.035) if dark else (v > 0.07), (cx, dr, v)
    # stitch at half resolution (2 × 2 box) to keep the test fast; fov 202° is what makes the two
    # halves meet with these rim circles (194° leaves the woman at the seam doubled by ~8°)
    frame = frame.reshape(frame.shape[0] // 2, 2, frame.shape[1] // 2, 2, 3).mean(axis=(1, 3))
    res = {}
    for fov in (194.0, 202.0):
        res[fov] = stitch_dual_fisheye(frame, 160, clip=0.98, fov=fov, refine=False)[1].residual_before
    assert res[202.0] < res[194.0]
    out, rep = stitch_dual_fisheye(frame, 160, clip=0.98, fov=202.0)
    print(rep.summary())
    assert out.shape == (160, 320, 3) and np.isfinite(out).all()
    assert rep.residual_after < rep.residual_before
    assert max(abs(v) for v in rep.correction) < 4.0  # an interior optimum, far from the ±8° bound
    # the refined seam beats a deliberately mis-turned back lens (parallax of the photographer,
    # 40 cm from the lenses, keeps the residual of this real frame well above the synthetic one)
    off = stitch_fisheyes(
        *np.split(frame[:, : 2 * (frame.shape[1] // 2)], 2, axis=1),
        rep.front,
        rep.back.rotated(6.0, 0.0, 0.0),
        160,
        refine=False,
        clip=0.98,
    )[1]
    assert rep.residual_after < off.residual_before


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_cli_stitch_pair_dual_and_exposures(tmp_path, probe, capsys):
    front, back = _lenses()
    fi = render_fisheye(probe, "latlong", front, N)
    bi = render_fisheye(probe, "latlong", back, N)
    peak = float(fi.max())
    write_image(tmp_path / "f.exr", fi)
    write_image(tmp_path / "b.exr", bi)
    out = tmp_path / "p.exr"
    assert main(["probe", "stitch", str(tmp_path / "f.exr"), str(tmp_path / "b.exr"), "-o", str(out), "--size", "64",
                 "--no-refine", "-q"]) == 0  # fmt: skip
    assert read_image(out).shape == (64, 128, 3)
    write_image(tmp_path / "d.exr", np.concatenate([fi, bi], axis=1))
    assert main(["probe", "stitch", "--dual", str(tmp_path / "d.exr"), "-o", str(tmp_path / "d.hdr"), "--size",
                 "32", "--no-refine"]) == 0  # fmt: skip
    assert "seam residual" in capsys.readouterr().out
    times = [1 / 8, 1 / 64, 1 / 512]
    files = []
    for lens_img, nm in ((fi, "f"), (bi, "b")):
        for k, t in enumerate(times):
            p = tmp_path / f"{nm}{k}.png"
            write_image(p, _gamma_codes(lens_img / peak * 4, t * 8).astype(np.float32) / 255.0)
            files.append(str(p))
    rc = main(["probe", "stitch", *files, "--times", "1/8,1/64,1/512", "-o", str(tmp_path / "h.exr"), "--size",
               "32", "--no-refine", "-q"])  # fmt: skip
    assert rc == 0 and read_image(tmp_path / "h.exr").max() > 1.0
    # user errors: odd count, both forms, bad circle, overwriting an input, times count
    assert main(["probe", "stitch", files[0], "-o", str(tmp_path / "x.hdr")]) == 2
    assert main(["probe", "stitch", files[0], files[3], "--dual", files[1], "-o", str(tmp_path / "x.hdr")]) == 2
    assert main(["probe", "stitch", files[0], files[3], "--circle", "1,2", "-o", str(tmp_path / "x.hdr")]) == 2
    assert main(["probe", "stitch", files[0], files[3], "-o", files[0]]) == 2
    assert main(["probe", "stitch", *files, "--times", "1/8,1/64", "-o", str(tmp_path / "x.hdr")]) == 2
