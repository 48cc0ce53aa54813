"""Benchmark of the Weiss (2001) reflectance estimator (relightviewer.intrinsic).

Prints markdown tables:

1. time and peak memory for 26 RGB images of 1024x768 (the thesis's count; its Matlab code took
   5-15 minutes), against a naive numpy peer (``np.nanmedian`` over the full stacks + the same
   DCT solve) and the per-pixel median/max baselines, each in a fresh child process so that peak
   RSS is its own;
2. LMSE (Grosse et al. 2009, 20-px windows, step 10) on synthetic walls with known albedo, for
   Weiss and the naive baselines (goal: Weiss < 0.05x the better baseline);
3. the DCT Poisson solve against a sparse least-squares solve (accuracy, time);
4. the real everett_kitchen2 sequence: light-dependent structure (see tests/intrinsic);
5. rectification: time and aliasing.

Usage: ``.venv/bin/python benchmarks/bench_reflectance.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CHILD = r"""
import json, sys, time, tracemalloc
import numpy as np
sys.path.insert(0, sys.argv[1])
from relightviewer.intrinsic import estimate_reflectance
from relightviewer.intrinsic.poisson import integrate_gradients
path, mode, repeats = sys.argv[2], sys.argv[3], int(sys.argv[4])
def hwm_mb():
    # VmHWM: this process's peak resident set (ru_maxrss survives exec and would include the parent's)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")
stack = np.load(path)                      # (N, H, W, 3) float32
images = list(stack)
rss_inputs = hwm_mb()
mask = None
if mode == "weiss-mask":
    mask = np.ones(stack.shape[1:3], bool); mask[200:500, 300:700] = False; mode = "weiss"
def naive(images):
    # the straightforward numpy peer: full (N, H, W) log stacks, np.nanmedian, same DCT solve
    out = np.empty(images[0].shape, np.float32)
    for c in range(images[0].shape[2]):
        with np.errstate(divide="ignore"):
            lg = np.log(np.stack([im[..., c] for im in images]).astype(np.float64))
        lg[~np.isfinite(lg)] = np.nan
        gx = np.nan_to_num(np.nanmedian(np.diff(lg, axis=2), axis=0))
        gy = np.nan_to_num(np.nanmedian(np.diff(lg, axis=1), axis=0))
        out[..., c] = np.exp(integrate_gradients(gx, gy))
    return out
times = []
for _ in range(repeats):
    t0 = time.perf_counter()
    if mode == "naive":
        naive(images)
    else:
        estimate_reflectance(images, mask, method={"weiss": "weiss2001"}.get(mode, mode), workers=2)
    times.append(time.perf_counter() - t0)
tracemalloc.start()
if mode == "naive":
    naive(images)
else:
    estimate_reflectance(images, mask, method={"weiss": "weiss2001"}.get(mode, mode), workers=2)
traced = tracemalloc.get_traced_memory()[1] / 2**20
tracemalloc.stop()
print(json.dumps({"times": times, "rss_inputs_mb": rss_inputs,
                  "peak_rss_mb": hwm_mb(), "traced_mb": traced}))
"""


def _child(path: str, mode: str, repeats: int) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(ROOT), path, mode, str(repeats)], capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_speed(quick: bool) -> None:
    from relightviewer.intrinsic import synthetic_wall

    h, w, n = (384, 512, 26) if quick else (768, 1024, 26)
    t0 = time.perf_counter()
    seq = synthetic_wall(h, w, n_images=n, seed=1, noise=0.01)
    gen = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "stack.npy")
        np.save(path, seq.images)
        del seq
        print(f"### Speed and memory: {n} images of {w}x{h} RGB float32, 2 worker threads\n")
        print(f"(synthetic wall generated in {gen:.1f} s; inputs {n * h * w * 12 / 2**20:.0f} MB)\n")
        print("| method | time (median of 3) | ratio to weiss2001 | peak RSS | RSS with inputs | traced numpy peak |")
        print("|---|---|---|---|---|---|")
        rows = [("weiss2001", "weiss", 3), ("weiss2001, 300x400 masked hole", "weiss-mask", 3)]
        rows += [("median baseline", "median", 3), ("max baseline", "max", 3), ("naive numpy peer", "naive", 1)]
        base = None
        for label, mode, rep in rows:
            r = _child(path, mode, rep)
            t = float(np.median(r["times"]))
            base = t if base is None else base
            print(
                f"| {label} | {t:.2f} s | {t / base:.2f} | {r['peak_rss_mb']:.0f} MB | {r['rss_inputs_mb']:.0f} MB "
                f"| {r['traced_mb']:.0f} MB |"
            )
        print(
            "\nGoal: < 5 s and < 2 GB.  Thesis (Matlab, 26 images): 5-15 minutes.  The naive peer runs once "
            "(its time is the same order each run).\n"
        )


def bench_median(quick: bool) -> None:
    from relightviewer.intrinsic.weiss2001 import masked_median

    n, h, w = (26, 384, 512) if quick else (26, 768, 1024)
    rng = np.random.default_rng(0)
    x = rng.standard_normal((n, h, w), dtype=np.float32)
    x[rng.random(x.shape) < 0.05] = np.nan
    print(f"### Masked median over t of a ({n}, {h}, {w}) float32 stack, 5 % invalid (NaN), one thread\n")
    print("| implementation | time | ratio |")
    print("|---|---|---|")
    t0 = time.perf_counter()
    ref = np.nanmedian(x, axis=0)
    t_nan = time.perf_counter() - t0
    t0 = time.perf_counter()
    med, count = masked_median(x.copy())
    t_sort = time.perf_counter() - t0
    assert np.allclose(med[count > 0], ref[count > 0])
    t0 = time.perf_counter()
    np.median(np.nan_to_num(x), axis=0)
    t_plain = time.perf_counter() - t0
    print(f"| masked_median (sort, NaNs last, middle valid entries) | {t_sort:.2f} s | 1.00 |")
    print(f"| np.nanmedian | {t_nan:.2f} s | {t_nan / t_sort:.1f} |")
    print(f"| np.median (no mask: wrong with invalid samples) | {t_plain:.2f} s | {t_plain / t_sort:.1f} |")
    print()


def bench_accuracy(quick: bool) -> None:
    from relightviewer.intrinsic import estimate_reflectance, lmse, synthetic_wall

    print("### LMSE on synthetic walls (Grosse et al. 2009: 20-px windows, step 10)\n")
    print("| sequence | weiss2001 | per-pixel median | per-pixel max | weiss / better baseline |")
    print("|---|---|---|---|---|")
    size = (144, 192) if quick else (240, 320)
    cases = [
        ("26 images, noise-free", dict(n_images=26), None),
        ("26 images, 1 % noise", dict(n_images=26, noise=0.01), None),
        ("26 images, 8-bit, 1 % noise, clipped", dict(n_images=26, noise=0.01, quantize_bits=8, exposure=0.5), 1.0),
        (
            "26 images, 6 passers-by + 5 opened windows, 1 % noise",
            dict(n_images=26, noise=0.01, transients=6, open_windows=5),
            None,
        ),
        ("8 images, 1 % noise", dict(n_images=8, noise=0.01), None),
        ("2 images, 1 % noise", dict(n_images=2, noise=0.01), None),
        ("100 images, 1 % noise", dict(n_images=100, noise=0.01), None),
    ]
    for label, kw, sat in cases:
        vals = {"weiss": [], "median": [], "max": []}
        for seed in (1, 2, 3):
            seq = synthetic_wall(*size, seed=seed, **kw)
            for m, key in (("weiss2001", "weiss"), ("median", "median"), ("max", "max")):
                res = estimate_reflectance(seq.images, method=m, saturation=sat, keep_images=False)
                vals[key].append(lmse(seq.albedo, res.reflectance))
        wv, mv, xv = (float(np.mean(vals[k])) for k in ("weiss", "median", "max"))
        print(f"| {label} | {wv:.3g} | {mv:.3g} | {xv:.3g} | {wv / min(mv, xv):.3g} |")
    print(f"\n{size[1]}x{size[0]} walls, mean over seeds 1-3.  Goal: ratio < 0.05.\n")


def bench_poisson() -> None:
    import scipy.sparse as sp
    import scipy.sparse.linalg as spl

    from relightviewer.intrinsic.poisson import integrate_gradients

    print("### DCT Poisson solve vs sparse least squares (random, non-integrable gradients)\n")
    print("| grid | DCT time | sparse spsolve time | ratio | max abs difference |")
    print("|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    integrate_gradients(np.zeros((8, 7)), np.zeros((7, 8)))  # warm up scipy.fft
    for h, w in ((96, 128), (192, 256)):
        gx = rng.standard_normal((h, w - 1))
        gy = rng.standard_normal((h - 1, w))
        t_dct = float("inf")
        for _ in range(5):  # best of 5: the machine is shared
            t0 = time.perf_counter()
            x = integrate_gradients(gx, gy)
            t_dct = min(t_dct, time.perf_counter() - t0)

        def d(n):
            return sp.diags([-np.ones(n - 1), np.ones(n - 1)], [0, 1], shape=(n - 1, n))

        a = sp.vstack([sp.kron(sp.eye(h), d(w)), sp.kron(d(h), sp.eye(w))]).tocsc()
        b = np.concatenate([gx.ravel(), gy.ravel()])
        t0 = time.perf_counter()
        lap = (a.T @ a).tolil()
        lap[0, :] = 0
        lap[0, 0] = 1  # pin one pixel (the constant mode)
        rhs = a.T @ b
        rhs[0] = 0
        y = spl.spsolve(lap.tocsc(), rhs)
        t_sp = time.perf_counter() - t0
        y -= y.mean()
        err = np.abs(x.ravel() - y).max()
        print(f"| {w}x{h} | {t_dct * 1e3:.1f} ms | {t_sp * 1e3:.0f} ms | {t_sp / t_dct:.0f}x | {err:.1e} |")
    print()


def bench_everett() -> None:
    from relightviewer.imageio import read_image
    from relightviewer.intrinsic import estimate_reflectance
    from relightviewer.intrinsic.linearize import srgb_to_linear

    folder = ROOT.parent / "shared" / "data" / "multilight" / "everett_kitchen2" / "everett_kitchen2"
    if not folder.is_dir():
        print("### everett_kitchen2: skipped (shared data not found)\n")
        return
    ims = [srgb_to_linear(read_image(folder / f"dir_{i}_mip6.jpg")) for i in range(25)]

    def structure(j):
        lj = np.log(np.maximum(j.astype(np.float64), 1e-4))
        v = []
        for im in ims:
            ll = np.log(np.maximum(im.astype(np.float64), 1e-4)) - lj
            v.append(np.abs(np.diff(ll, axis=1)).mean() + np.abs(np.diff(ll, axis=0)).mean())
        return float(np.mean(v))

    def within_material(j):
        from PIL import Image
        from scipy import ndimage

        lab = np.asarray(Image.open(folder / "materials_mip4.png"))[2::4, 2::4][:62, :93]
        y = np.log(np.maximum(j @ np.array([0.2126, 0.7152, 0.0722]), 1e-4))
        tot = n = 0.0
        for label in np.unique(lab):
            if label == 0:
                continue
            m = ndimage.binary_erosion(lab == label)
            if m.sum() >= 20:
                v = y[m]
                tot += float(((v - v.mean()) ** 2).sum())
                n += v.size
        return tot / n

    r = estimate_reflectance(ims, saturation=1.0).reflectance
    med = np.median(np.stack(ims), axis=0)
    mx = np.max(np.stack(ims), axis=0)
    s_in = [structure(i) for i in ims]
    w_in = [within_material(i) for i in ims]
    print("### everett_kitchen2 (25 flash directions, 93x62, sRGB-decoded)\n")
    print("S(J) = mean over lights of the mean |log-gradient| of I_t / J (light-dependent structure left in the")
    print("illumination images); V(J) = pooled within-material variance of log luminance (materials_mip4 labels,")
    print("eroded by 1 px).\n")
    print("| estimate J | S(J) | V(J) |")
    print("|---|---|---|")
    print(f"| weiss2001 | {structure(r):.3f} | {within_material(r):.3f} |")
    print(f"| best single input | {min(s_in):.3f} | {min(w_in):.3f} |")
    print(f"| median single input | {np.median(s_in):.3f} | {np.median(w_in):.3f} |")
    print(f"| per-pixel median | {structure(med):.3f} | {within_material(med):.3f} |")
    print(f"| per-pixel max | {structure(mx):.3f} | {within_material(mx):.3f} |")
    print()


def bench_rectify() -> None:
    from relightviewer.intrinsic.rectify import rectify

    print("### Rectification (four-point homography, adaptive supersampling)\n")
    rng = np.random.default_rng(0)
    img = rng.random((768, 1024, 3)).astype(np.float32)
    corners = [80, 60, 990, 20, 1000, 740, 40, 700]
    print("| case | time | note |")
    print("|---|---|---|")
    for size in ((1024, 768), (512, 384), (256, 192)):
        t0 = time.perf_counter()
        rectify(img, corners, size)
        print(f"| 1024x768 photo -> {size[0]}x{size[1]} | {time.perf_counter() - t0:.2f} s | adaptive samples |")
    yy, xx = np.mgrid[0:600, 0:600]
    checker = ((yy + xx) % 2).astype(np.float32)
    cs = [0, 0, 600, 0, 600, 600, 0, 600]
    f = np.abs(rectify(checker, cs, (70, 70)) - 0.5).max()
    a = np.abs(rectify(checker, cs, (70, 70), samples=1) - 0.5).max()
    print(f"| 1-px checker 600 -> 70 | | max error vs 0.5: filtered {f:.3f}, one bilinear sample {a:.3f} |")
    print()


def _load_note() -> None:
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"(load average at the end: {load}; timings scale with it on this shared machine)\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (development)")
    args = ap.parse_args()
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(
        f"## Reflectance (Weiss 2001) — {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
        f"{os.cpu_count()} CPUs, load average at start {load}\n"
    )
    bench_speed(args.quick)
    bench_median(args.quick)
    bench_accuracy(args.quick)
    bench_poisson()
    bench_everett()
    bench_rectify()
    _load_note()


if __name__ == "__main__":
    main()
