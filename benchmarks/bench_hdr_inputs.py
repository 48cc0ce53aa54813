"""Photographers' inputs (issue 16 part 3): hand-held alignment and RAW brackets, time and accuracy.

1. Hand-held bracket: 8 exposures of 1024x384, 1 stop apart, 8-bit gamma camera, each seen
   through a random hand-held motion (rotation up to 1 degree, zoom up to 1 %, shift up to 6 px,
   a little tilt) except the reference (the median time).  Reported for ``--align translation``
   (Ward's MTB) and ``--align homography`` (hdr/align_ecc.py): alignment time, median and 95th
   percentile displacement error at usable (unclipped) pixels, and the merged radiance's median
   error against the truth (the merge with the true curve, so only the alignment differs).  The
   same bracket without motion shows what the homography aligner invents on a tripod stack.
2. RAW bracket: 3 DNGs of 3000x2000 (hdr/dng.py: RGGB, 14-bit levels), 4 stops apart:
   ``run_merge`` (LibRaw demosaic, linear merge, camera matrix), its time and the median error.

Usage:  python benchmarks/bench_hdr_inputs.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _scene(h, w, seed=0):
    import cv2

    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w] / np.array([h, w])[:, None, None]
    lum = np.exp(np.log(1e3) * (0.15 + 0.7 * x) - 4.0)
    tex = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 2.0)
    lum = lum * np.exp(0.5 * (tex - tex.mean()) / tex.std())
    colour = np.stack([1.0 + 0.3 * np.sin(6 * x), 1.0 + 0.2 * np.cos(5 * y), 1.0 - 0.25 * x * y], axis=-1)
    return lum[..., None] * colour


def _move(rng, h, w):
    a = np.deg2rad(rng.uniform(-1, 1))
    s = 1 + rng.uniform(-0.01, 0.01)
    tx, ty = rng.uniform(-6, 6, 2)
    px, py = rng.uniform(-2e-5, 2e-5, 2)
    c = np.array([[1, 0, w / 2], [0, 1, h / 2], [0, 0, 1]])
    m = np.array([[s * np.cos(a), -s * np.sin(a), tx], [s * np.sin(a), s * np.cos(a), ty], [px, py, 1]])
    return c @ m @ np.linalg.inv(c)


def _median_rel(est, truth):
    s = np.exp(np.median(np.log(truth) - np.log(np.maximum(est, 1e-30)), axis=(0, 1)))
    return float(np.median(np.abs(est * s - truth) / truth))


def _errors(found, true_move, usable, shape):
    h, w = shape
    yy, xx = np.mgrid[8 : h - 8 : 4, 8 : w - 8 : 4]
    pts = np.stack([xx.ravel(), yy.ravel(), np.ones(xx.size)], axis=1)
    t = pts @ np.linalg.inv(true_move).T
    t = t[:, :2] / t[:, 2:]
    ok = (t[:, 0] >= 0) & (t[:, 0] < w - 1) & (t[:, 1] >= 0) & (t[:, 1] < h - 1)
    ok[ok] = usable[t[ok, 1].astype(int), t[ok, 0].astype(int)] > 0
    g = pts @ found.T
    return np.linalg.norm(g[:, :2] / g[:, 2:] - t, axis=1)[ok]


def handheld(moving: bool, repeats: int) -> list[str]:
    import cv2

    from relightviewer.hdr import align_stack, as_stack, merge_exposures
    from relightviewer.hdr.align_ecc import _ranks, align_homography
    from relightviewer.hdr.synthetic import camera_response, true_response

    h, w, P = 384, 1024, 8
    radiance = _scene(h, w)
    times = 2.0 ** np.arange(P) / 256
    key = 0.18 / np.median(radiance * times[P // 2])
    rng = np.random.default_rng(1)
    moves = [(_move(rng, h, w) if moving and j != P // 2 else np.eye(3)) for j in range(P)]
    codes = []
    for t, m in zip(times, moves):
        seen = cv2.warpPerspective(radiance.astype(np.float32), m, (w, h),
                                   flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT)
        codes.append(np.round(255 * np.clip(camera_response("gamma", seen * t * key), 0, 1)).astype(np.uint8))
    stack = as_stack(codes, times)
    curve = true_response("gamma")
    rows = []
    for name in ("translation", "homography"):
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            if name == "translation":
                aligned, shifts, box = align_stack(stack)
                hs = np.array([[[1, 0, -dx], [0, 1, -dy], [0, 0, 1.0]] for dy, dx in shifts])
            else:
                aligned, hs, box = align_homography(stack)
            best = min(best, time.perf_counter() - t0)
        err = np.concatenate([_errors(hs[j], moves[j], _ranks(codes[j])[1], (h, w))
                              for j in range(P) if j != P // 2])
        merged = merge_exposures(aligned, response=curve).radiance
        y0, y1, x0, x1 = box
        rel = _median_rel(merged, radiance[y0:y1, x0:x1])
        rows.append(f"| {'hand-held' if moving else 'tripod'} | {name} | {best:.3f} | {np.median(err):.2f} | "
                    f"{np.percentile(err, 95):.2f} | {x1 - x0}x{y1 - y0} | {100 * rel:.2f} % |")
    return rows


def raw_bracket(quick: bool) -> list[str]:
    from relightviewer.hdr import dng
    from relightviewer.tasks.merge import MergeOptions, run_merge

    h, w = (1000, 1500) if quick else (2000, 3000)
    radiance = _scene(h, w, seed=2)
    radiance /= np.percentile(radiance, 99.5)
    exposures = [1 / 1000, 1 / 60, 1 / 4]  # 4 stops apart
    with tempfile.TemporaryDirectory() as folder:
        paths = [dng.write_dng(Path(folder) / f"IMG_{k}.dng", dng.mosaic(radiance * 1000 * e), e, 8.0, 100)
                 for k, e in enumerate(exposures)]
        t0 = time.perf_counter()
        result = run_merge(MergeOptions(paths, raw_wb="none"))
        elapsed = time.perf_counter() - t0
    rel = _median_rel(result.radiance, radiance)
    return [f"| {w}x{h} x 3 DNG | {elapsed:.2f} | {100 * rel:.3f} % | {result.merge.saturated} |"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one repeat, a smaller RAW bracket")
    args = parser.parse_args()
    repeats = 1 if args.quick else 3
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    print(f"## HDR inputs (issue 16 part 3): {stamp}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f}\n")
    print(f"### Alignment: 8 x 1024x384, 1 stop apart (best of {repeats})\n")
    print("| bracket | --align | time s | median error px | p95 px | crop | merged radiance error |")
    print("|---|---|---|---|---|---|---|")
    for moving in (True, False):
        for row in handheld(moving, repeats):
            print(row)
    print("\n### RAW merge (LibRaw demosaic + linear merge + camera matrix)\n")
    print("| bracket | run_merge s | median radiance error | saturated in every exposure |")
    print("|---|---|---|---|")
    for row in raw_bracket(args.quick):
        print(row)


if __name__ == "__main__":
    main()
