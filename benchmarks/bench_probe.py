"""Light-probe benchmarks: conversions (time, power conservation, accuracy), fisheye stitching
(2 × 1280² → 2048 × 1024, goal < 1 s on 2 cores) and mirror balls.

The peer for conversions is a plain bilinear remap with OpenCV (``cv2.remap`` of the output
pixel centres, no area filtering, no peak handling), the usual quick way to convert a probe;
for stitching it is ``cv2.remap`` with maps computed once and cached (what video stitchers do:
the lower bound for the per-frame work).

Run: ``.venv/bin/python benchmarks/bench_probe.py [--quick]``; prints markdown tables.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from relightviewer.imageio import read_image  # noqa: E402
from relightviewer.probe import layouts as L  # noqa: E402
from relightviewer.probe.convert import convert_probe, probe_power  # noqa: E402
from relightviewer.probe.fisheye import (  # noqa: E402
    BACK_BASE,
    FisheyeLens,
    _latlong_dirs,
    fisheye_pixels,
    render_fisheye,
    stitch_fisheyes,
)
from relightviewer.probe.mirrorball import combine_mirrorballs  # noqa: E402

DATA = (ROOT / ".." / "shared" / "data").resolve()


def best_of(fn, n=3):
    best = math.inf
    out = None
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _pixel_dirs(layout, n):
    if layout == "latlong":
        return L.latlong_directions(n)
    if layout in L.DISK_LAYOUTS:
        return L.disk_directions(layout, n)[0]
    return L.cube_directions(n)


def cv2_convert(ll, layout, n):
    """Peer: plain bilinear look-up of every output pixel centre with cv2.remap."""
    import cv2

    d = _pixel_dirs(layout, n)
    x, y = L.direction_to_latlong(d, ll.shape[0])
    x, y = (x - 0.5).astype(np.float32), (y - 0.5).astype(np.float32)
    shape = x.shape
    out = cv2.remap(ll, x.reshape(-1, shape[-1]), y.reshape(-1, shape[-1]), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_WRAP)  # fmt: skip
    out = out.reshape(shape + (3,))
    if layout in L.DISK_LAYOUTS:
        out[~L.disk_directions(layout, n)[1]] = 0
    return out


def smooth(d):
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([1.5 + 0.8 * y + 0.3 * x * z, 1.2 + 0.5 * np.sin(2 * x) + 0.2 * z, 1.0 + 0.4 * (x * x - y * z)],
                    -1).astype(np.float32)  # fmt: skip


def bench_conversions(quick: bool):
    ll = read_image(DATA / "probes" / "rooitou_park_1k.hdr")
    p0 = probe_power(ll, "latlong")
    print("### Conversions of rooitou_park_1k (1024×512, sun 64,890)\n")
    print("| to | size | ours time (s) | ours power error | cv2.remap time (s) | cv2.remap power error | time ratio |")
    print("|---|---|---|---|---|---|---|")
    cases = [("cube", 256), ("cube", 64), ("cube", 16), ("latlong", 128), ("angular", 512), ("mirrorball", 256)]
    if quick:
        cases = cases[1:3]
    for layout, n in cases:
        t, out = best_of(lambda layout=layout, n=n: convert_probe(ll, "latlong", layout, size=n))
        tc, outc = best_of(lambda layout=layout, n=n: cv2_convert(ll, layout, n))
        e = np.abs(probe_power(out, layout) / p0 - 1).max()
        ec = np.abs(probe_power(outc, layout) / p0 - 1).max()
        print(f"| {layout} | {n} | {t:.3f} | {100 * e:.3f} % | {tc:.3f} | {100 * ec:.2f} % | {t / tc:.1f}× |")
    print()

    print("### Accuracy\n")
    print("| test | result |")
    print("|---|---|")
    h = 128
    sm = smooth(L.latlong_directions(h))
    back = convert_probe(convert_probe(sm, "latlong", "cube", 96), "cube", "latlong", h)
    print(f"| smooth map latlong {h} → cube 96 → latlong: max relative error | {np.abs(back / sm - 1).max():.2e} |")
    cube = read_image(DATA / "cubemaps" / "KernerEnvCube.exr")
    kll = read_image(DATA / "cubemaps" / "KernerEnvLatLong.exr")
    t, out = best_of(lambda: convert_probe(cube, "strip", "latlong", size=512), 1)
    from scipy.ndimage import gaussian_filter

    def blurred(a, b):
        return np.abs(gaussian_filter(a, (2, 2, 0)) - gaussian_filter(b, (2, 2, 0))).mean() / np.abs(b).mean()

    print(f"| KernerEnvCube strip → latlong vs KernerEnvLatLong (σ=2 px, mean rel.) | {blurred(out, kll):.4f} "
          f"(mirrored: {blurred(out, kll[:, ::-1]):.3f}); {t:.2f} s |")  # fmt: skip
    print()


def _fisheyes():
    d = _latlong_dirs(256, np.float64)
    probe = smooth(d) * (1 + 0.3 * np.sin(20 * d[..., :1]) * np.cos(14 * d[..., 1:2])).astype(np.float32)
    front = FisheyeLens(639.5, 639.5, 635.0, 194.0)
    back = FisheyeLens(640.5, 638.0, 633.0, 194.0, rotation=BACK_BASE)
    fi = render_fisheye(probe, "latlong", front, 1280, supersample=1)
    bi = render_fisheye(probe, "latlong", back.rotated(0.8, -0.5, 0.3), 1280, supersample=1)
    return fi, bi, front, back


def cv2_cached_stitch(fi, bi, maps):
    import cv2

    (xf, yf, wf), (xb, yb, wb) = maps
    a = cv2.remap(fi, xf, yf, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    b = cv2.remap(bi, xb, yb, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return (a * wf[..., None] + b * wb[..., None]) / np.maximum(wf + wb, 1e-6)[..., None]


def bench_stitch(quick: bool):
    fi, bi, front, back = _fisheyes()
    print("### Fisheye stitching: 2 × 1280² → 2048 × 1024 lat-long\n")
    print("| variant | time (s) | note |")
    print("|---|---|---|")
    t, (out, rep) = best_of(lambda: stitch_fisheyes(fi, bi, front, back, 1024, refine=False, equalise=False))
    print(f"| ours, circles given, no refinement | {t:.3f} | goal < 1 s |")
    t2, _ = best_of(lambda: stitch_fisheyes(fi, bi, front, back, 1024, refine=False), 3)
    print(f"| ours + colour equalisation | {t2:.3f} | |")
    d = _latlong_dirs(1024)
    maps = []
    for lens in (front, back):
        x, y, th = fisheye_pixels(d, lens)
        maps.append((x, y, (th <= np.pi / 2).astype(np.float32)))
    tc, _ = best_of(lambda: cv2_cached_stitch(fi, bi, maps))
    print(f"| cv2.remap with cached maps (peer, hard seam) | {tc:.3f} | ours / peer = {t / tc:.1f}× |")
    if not quick:
        t3, (out3, rep3) = best_of(lambda: stitch_fisheyes(fi, bi, height=1024), 1)
        print(f"| ours, circles detected + rotation refined | {t3:.3f} | {rep3.summary()} |")
        t4, (out4, rep4) = best_of(lambda: stitch_fisheyes(fi, bi, height=512), 1)
        print(f"| same, 1024 × 512 output | {t4:.3f} | correction {tuple(round(c, 2) for c in rep4.correction)} "
              f"(true 0.80, -0.50, 0.30) |")  # fmt: skip
    print()


def _hough(half):
    """Peer circle detector: OpenCV's gradient Hough transform on the 8-bit luminance."""
    import cv2

    g = cv2.medianBlur(np.clip(half.mean(-1) * 255, 0, 255).astype(np.uint8), 5)
    n = min(half.shape[:2])
    c = cv2.HoughCircles(g, cv2.HOUGH_GRADIENT, dp=2, minDist=4 * n, param1=60, param2=30,
                         minRadius=int(0.4 * n), maxRadius=int(0.6 * n))  # fmt: skip
    return None if c is None else tuple(float(v) for v in c[0, 0])


def bench_gear360(quick: bool):
    """The real Gear 360 dual-fisheye frame: circle detection and the seam at 194° and 202°."""
    path = DATA / "fisheye" / "gear360" / "extract.png"
    if not path.exists():
        print(f"(skipped the Gear 360 frame: {path} not found)\n")
        return
    from relightviewer.intrinsic.linearize import srgb_to_linear
    from relightviewer.probe.fisheye import _band_points, _residual, detect_dual_circles, stitch_dual_fisheye
    from relightviewer.probe.fisheye_circle import detect_circle_rays

    frame = read_image(path)
    half_w = frame.shape[1] // 2
    print("### Gear 360 frame (2560 × 1280): image circles\n")
    print("README's hand measurement: (634, 633) r≈630 and (1920, 636) r≈634 — the bounding box of")
    print("circles that run past the frame, not the rim.\n")
    print("| half | ours (rays + RANSAC) | time (s) | cv2.HoughCircles (peer) | time (s) |")
    print("|---|---|---|---|---|")
    for k, half in enumerate((frame[:, :half_w], frame[:, half_w:])):
        t, fit = best_of(lambda half=half: detect_circle_rays(half), 1)
        dx = k * half_w
        ours = (
            f"({fit.cx + dx:.1f}, {fit.cy:.1f}) r={fit.radius:.1f}; {fit.inliers:.0%} inliers, "
            f"coverage {fit.coverage:.0%}, rms {fit.rms:.2f} px"
        )
        if quick:
            print(f"| {'left' if k == 0 else 'right'} | {ours} | {t:.3f} | (skipped) | |")
            continue
        th, hc = best_of(lambda half=half: _hough(half), 1)
        peer = "none" if hc is None else f"({hc[0] + dx:.1f}, {hc[1]:.1f}) r={hc[2]:.1f}"
        print(f"| {'left' if k == 0 else 'right'} | {ours} | {t:.3f} | {peer} | {th:.3f} |")
    print()
    lin = srgb_to_linear(frame)
    clip = float(srgb_to_linear(np.float32(0.98)))
    (c1, c2), _ = detect_dual_circles(frame)
    left, right = np.ascontiguousarray(lin[:, :half_w]), np.ascontiguousarray(lin[:, half_w:])
    ref_f = FisheyeLens(c1[0], c1[1], c1[2], 202.0)
    ref_b = FisheyeLens(c2[0] - half_w, c2[1], c2[2], 202.0, rotation=BACK_BASE)
    pts = _band_points(ref_f, ref_b, math.radians(8.0), 512)
    print("### Gear 360 frame: seam (sRGB decoded to linear, clip 0.98)\n")
    print("Residual = mean |Δ log luminance| between the lenses (median removed) on one common set of")
    print(f"{pts.shape[0]} directions (8° band round the seam, elevation within ±50°), so rows compare;")
    print("+X is the side of the woman at the steps (metres away), −X the photographer's face (~40 cm).\n")
    print("| circles, fov | refined | time (s) | residual all / +X / −X | back correction (yaw, pitch, roll)° "
          "| colour gains back |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    nominal = ((639.5, 639.5, 640.0), (half_w + 639.5, 639.5, 640.0))
    cases = [
        ("nominal r=640 (old fallback)", nominal, 194.0),
        ("detected", (c1, c2), 194.0),
        ("detected", (c1, c2), 202.0),
    ]
    for label, circles, fov in cases:
        for refine in (False, True) if not quick else (False,):
            t, (out, rep) = best_of(
                lambda circles=circles, fov=fov, refine=refine: stitch_dual_fisheye(
                    lin, 1024, circles=circles, fov=fov, clip=clip, refine=refine
                ),
                1,
            )
            vals = [_residual(left, right, rep.front, rep.back, pts[m], clip)[0]
                    for m in (slice(None), pts[:, 0] > 0, pts[:, 0] < 0)]  # fmt: skip
            corr = ", ".join(f"{c:+.2f}" for c in rep.correction)
            gains = ", ".join(f"{g:.3f}" for g in rep.gains_back)
            print(f"| {label}, {fov:g}° | {'yes' if refine else 'no'} | {t:.3f} | "
                  f"{vals[0]:.3f} / {vals[1]:.3f} / {vals[2]:.3f} | {corr} | {gains} |")  # fmt: skip
    print()
    fovs = list(range(190, 212, 2))
    sweep = {}
    for side, m in (("+X", pts[:, 0] > 0), ("−X", pts[:, 0] < 0)):
        for fv in fovs:
            fr = FisheyeLens(c1[0], c1[1], c1[2], float(fv))
            bk = FisheyeLens(c2[0] - half_w, c2[1], c2[2], float(fv), rotation=BACK_BASE)
            sweep[side, fv] = _residual(left, right, fr, bk, pts[m], clip)[0]
    print("fov sweep, detected circles, no rotation (residual on the common set, per side):\n")
    print("| side | " + " | ".join(f"{fv}°" for fv in fovs) + " | best |")
    print("|---|" + "---|" * (len(fovs) + 1))
    for side in ("+X", "−X"):
        best = min(fovs, key=lambda fv, side=side: sweep[side, fv])
        print(f"| {side} | " + " | ".join(f"{sweep[side, fv]:.3f}" for fv in fovs) + f" | {best}° |")
    print()


def bench_mirrorball():
    d, inside = L.disk_directions("mirrorball", 512)
    a = smooth(d)
    from relightviewer.probe.rotation import rotate_directions, rotation_matrix

    b = smooth(rotate_directions(d, rotation_matrix(90, 0, 0)))
    a[~inside] = b[~inside] = 0
    t, (ll, w, rep) = best_of(lambda: combine_mirrorballs(a, b, 90.0, 256))
    truth = smooth(L.latlong_directions(256))
    err = np.abs(ll - truth).mean(-1) / truth.mean(-1)
    print("### Mirror balls\n")
    print("| case | time (s) | median / max relative error |")
    print("|---|---|---|")
    print(f"| two 512² views 90° apart → 512 × 256 | {t:.3f} | {np.median(err):.2e} / {err.max():.2e} |")
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer cases (for a smoke run)")
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"## bench_probe ({datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, {platform.machine()}, "
          f"{os.cpu_count()} CPUs, load average {load:.1f})\n")  # fmt: skip
    bench_conversions(args.quick)
    bench_stitch(args.quick)
    bench_gear360(args.quick)
    bench_mirrorball()


if __name__ == "__main__":
    main()
