"""HDR benchmark: relightviewer.hdr vs OpenCV (createCalibrateDebevec + createMergeDebevec).

Accuracy: synthetic brackets made from real probes (../shared/data/probes) through known camera
curves (gamma, S-curve, film-like; relightviewer.hdr.synthetic), 10 exposures one stop apart,
shot noise 1 % at white + read noise 0.2 %, 8-bit quantisation.  Reported per stack:

- median relative radiance error after one global scale per channel (log-median fit), for
  relightviewer (default: Debevec solve + noise-estimated weights), relightviewer with Debevec's hat
  weights, OpenCV, and the "floor": a merge with the *true* curve (with our weights and with the hat);
- RMS error of the recovered ln-response (hat-weighted over codes, each channel's constant removed).

Timing: response recovery + merge on the real taipei stack (768x510, 10 exposures) and on a
synthetic 1024x1024 10-exposure stack, best of N runs, both libraries in the same process.
OpenBLAS is pinned to one thread before numpy loads (on a shared 2-core machine a multi-threaded
256x256 Cholesky is slower, not faster); OpenCV is timed single-threaded and with its default
threads.

Whole process (issue 16): ``relightviewer hdr merge`` of 8 exposures of 1024x384 (PNG files of a
synthetic S-curve bracket) against a script that imports OpenCV, decodes the same files, runs
CalibrateDebevec + MergeDebevec and writes an .hdr: paired child processes, the order alternating
within each pair, median of the per-pair ratios.  The children get this machine's environment
without the one-thread BLAS pin above (both use their libraries' default threads) and with a
bytecode cache (PYTHONPYCACHEPREFIX; this sandbox sets PYTHONDONTWRITEBYTECODE, which an installed
package does not meet); one row without the cache shows what that costs.  ``--baseline DIR`` also
times a checkout of another revision (``git worktree add DIR REV``) the same way.

Debevec's memorial stack is not available on this machine, so no comparison with his published
radiance map is made.

Usage:  python benchmarks/bench_hdr.py [--quick] [--repeats N] [--process-only] [--pairs N] [--baseline DIR]
        python benchmarks/bench_hdr.py --s-families-only [--seed N] [--probes A,B] [--brackets 5x2,3x2]
                                       [--families tuned|held-out|all]
"""

from __future__ import annotations

import os

_CHILD_ENV = dict(os.environ)  # the whole-process children run as a user would, without the pin below
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from relightviewer.hdr import as_stack, merge_exposures, recover_response, times_for_files  # noqa: E402
from relightviewer.hdr.synthetic import bracket_times, make_stack  # noqa: E402
from relightviewer.hdr.weights import hat_weights  # noqa: E402
from relightviewer.imageio import read_image  # noqa: E402

__all__ = ["main"]

DATA = (ROOT / ".." / "shared" / "data").resolve()
PROBES = ("kiara_1_dawn", "forest_slope", "empty_warehouse_01", "venice_sunset")
CURVES = ("gamma", "s-curve", "film")


def median_rel_error(est: np.ndarray, truth: np.ndarray) -> float:
    e = est.astype(np.float64)
    s = np.exp(np.median(np.log(truth) - np.log(np.maximum(e, 1e-30)), axis=(0, 1)))
    return float(np.median(np.abs(e * s - truth) / truth))


def rms_ln_response(g: np.ndarray, g_true: np.ndarray) -> float:
    w = hat_weights(g.shape[0])[:, None]
    d = g - g_true
    d = d - (w * d).sum(0) / w.sum()
    return float(np.sqrt((w * d * d).sum() / (3 * w.sum())))


def opencv_hdr(codes, times, threads: int | None = 1):
    import cv2

    if threads is not None:
        cv2.setNumThreads(threads)
    t = np.asarray(times, dtype=np.float32)
    resp = cv2.createCalibrateDebevec().process(codes, t)
    rad = cv2.createMergeDebevec().process(codes, t, resp)
    return rad, resp  # OpenCV keeps the channel order it is given (RGB in, RGB out)


def accuracy(probes, curves, shot: float = 0.01, read: float = 0.002) -> list[str]:
    rows = [
        "| probe | curve | ours | ours (hat w) | OpenCV | floor (true curve, our w) | floor (true curve, hat) "
        "| ours / OpenCV | ours / floor | ours / floor-hat | RMS ln g ours | RMS ln g OpenCV |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    ratios_cv, ratios_floor, ratios_floor_hat = [], [], []
    for name in probes:
        path = DATA / "probes" / f"{name}_1k.hdr"
        if not path.is_file():
            continue
        rad = read_image(path).astype(np.float64)
        rad = np.maximum(rad, 1e-6 * rad.max())  # the metric divides by the truth
        for curve in curves:
            st = make_stack(rad, bracket_times(rad, 10, 1.0), curve, shot_noise=shot, read_noise=read, seed=1)
            stack = as_stack(st.codes, st.times)
            ours = merge_exposures(stack)
            ours_hat = merge_exposures(stack, response=ours.response, weights="hat")
            floor = merge_exposures(stack, response=st.true)
            floor_hat = merge_exposures(stack, response=st.true, weights="hat")
            cv_rad, cv_resp = opencv_hdr(st.codes, st.times)
            e = [median_rel_error(r, st.radiance) for r in
                 (ours.radiance, ours_hat.radiance, cv_rad, floor.radiance, floor_hat.radiance)]
            g_cv = np.log(np.maximum(cv_resp[:, 0, :].astype(np.float64), 1e-30))
            rc, rf, rfh = e[0] / e[2], e[0] / e[3], e[0] / e[4]
            ratios_cv.append(rc)
            ratios_floor.append(rf)
            ratios_floor_hat.append(rfh)
            rows.append(
                f"| {name} | {curve} | {e[0]:.4f} | {e[1]:.4f} | {e[2]:.4f} | {e[3]:.4f} | {e[4]:.4f} | "
                f"{rc:.2f} | {rf:.2f} | {rfh:.2f} | {rms_ln_response(ours.response.g, st.true.g):.4f} | "
                f"{rms_ln_response(g_cv, st.true.g):.4f} |"
            )
    rows.append("")
    rows.append(
        f"Worst ratios over all stacks: ours/OpenCV {max(ratios_cv):.2f} (goal ≤ 0.6), ours/floor "
        f"{max(ratios_floor):.2f} and ours/floor-hat {max(ratios_floor_hat):.2f} (goal ≤ 1.5).  Median of ours/OpenCV "
        f"{np.median(ratios_cv):.2f}."
    )
    return rows


def robertson_and_16bit(probe: str, curves) -> list[str]:
    """Robertson 2003 (ours vs OpenCV's CalibrateRobertson + MergeRobertson) and 16-bit input (ours only:
    OpenCV's calibration takes 8-bit images only)."""
    import cv2

    rad = read_image(DATA / "probes" / f"{probe}_1k.hdr").astype(np.float64)
    rad = np.maximum(rad, 1e-6 * rad.max())
    rows = [
        "| probe | curve | method | ours | OpenCV | ours / OpenCV | floor (true curve) | ours time | OpenCV time |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for curve in curves:
        st = make_stack(rad, bracket_times(rad, 10, 1.0), curve, seed=1)
        stack = as_stack(st.codes, st.times)
        t0 = time.perf_counter()
        ours = merge_exposures(stack, method="robertson2003")
        t1 = time.perf_counter()
        tt = st.times.astype(np.float32)
        cv2.setNumThreads(1)
        resp = cv2.createCalibrateRobertson().process(st.codes, tt)
        cv_rad = cv2.createMergeRobertson().process(st.codes, tt, resp)
        t2 = time.perf_counter()
        floor = merge_exposures(stack, method="robertson2003", response=st.true)
        e, ec, ef = (median_rel_error(r, st.radiance) for r in (ours.radiance, cv_rad, floor.radiance))
        rows.append(f"| {probe} | {curve} | robertson2003, 8 bit | {e:.4f} | {ec:.4f} | {e / ec:.2f} | {ef:.4f} | "
                    f"{(t1 - t0) * 1e3:.0f} ms | {(t2 - t1) * 1e3:.0f} ms (1 thread) |")
        t0 = time.perf_counter()
        many = merge_exposures(stack, method="robertson2003", n_samples=65536)
        t1 = time.perf_counter()
        e = median_rel_error(many.radiance, st.radiance)
        rows.append(f"| {probe} | {curve} | robertson2003, 8 bit, 65536 samples | {e:.4f} | {ec:.4f} | {e / ec:.2f} | "
                    f"{ef:.4f} | {(t1 - t0) * 1e3:.0f} ms | |")
    for curve in curves:
        st = make_stack(rad, bracket_times(rad, 10, 1.0), curve, bit_depth=16, seed=1)
        stack = as_stack(st.codes, st.times)
        t0 = time.perf_counter()
        ours = merge_exposures(stack, n_bins=1024, n_samples=8192)
        t1 = time.perf_counter()
        floor = merge_exposures(stack, response=st.true)
        e, ef = (median_rel_error(r, st.radiance) for r in (ours.radiance, floor.radiance))
        rows.append(f"| {probe} | {curve} | debevec1997, 16 bit, 1024 bins | {e:.4f} | n/a | n/a | {ef:.4f} | "
                    f"{(t1 - t0) * 1e3:.0f} ms | n/a |")
    return rows


def _interleaved(fns: dict, repeats: int) -> dict:
    """Best time of each function over ``repeats`` rounds; one round runs every function once, so
    all of them see the same (shared, noisy) machine load."""
    best = {k: np.inf for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def timing(repeats: int, default_threads: int) -> list[str]:
    stacks = []
    taipei = DATA / "stacks" / "taipei"
    if taipei.is_dir():
        paths = sorted(taipei.glob("DSC_*.png"))
        s = as_stack(paths, times_for_files(paths, taipei / "image_list.txt"))
        stacks.append(("taipei 768x510 x10 (real)", s.codes, s.times))
    probe = DATA / "probes" / "kiara_1_dawn_1k.hdr"
    if probe.is_file():
        rad = read_image(probe).astype(np.float64)
        rad = np.concatenate([rad, rad[::-1]], axis=0)  # 1024 x 1024
        st = make_stack(rad, bracket_times(rad, 10, 1.0), "s-curve", seed=2)
        stacks.append(("synthetic 1024x1024 x10", st.codes, st.times))
    rows = [
        "| stack | ours: response only | ours: merge, given curve | ours total | OpenCV 1 thread "
        "| OpenCV default threads | ratio (1 thread) | ratio (default threads) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    import cv2

    for label, codes, times in stacks:
        stack = as_stack(codes, times, check_order=False)
        curve = recover_response(stack)
        fns = {
            "resp": lambda stack=stack: recover_response(stack),
            "merge": lambda stack=stack, curve=curve: merge_exposures(stack, response=curve),
            "total": lambda stack=stack: merge_exposures(stack),
            "cv1": lambda codes=codes, times=times: opencv_hdr(codes, times, 1),
            "cvd": lambda codes=codes, times=times: opencv_hdr(codes, times, default_threads),
        }
        best = _interleaved(fns, repeats)
        t_resp, t_merge, t_total, t_cv1, t_cvd = (best[k] for k in ("resp", "merge", "total", "cv1", "cvd"))
        cv2.setNumThreads(default_threads)
        rows.append(
            f"| {label} | {t_resp * 1e3:.0f} ms | {t_merge * 1e3:.0f} ms | {t_total * 1e3:.0f} ms | "
            f"{t_cv1 * 1e3:.0f} ms | {t_cvd * 1e3:.0f} ms | {t_total / t_cv1:.2f} | {t_total / t_cvd:.2f} |"
        )
    rows.append("")
    rows.append(
        "ours total = `merge_exposures(stack)` (sampling, sparse Debevec solve, noise-weight estimate, merge) on "
        "already decoded codes; OpenCV = `CalibrateDebevec().process` + `MergeDebevec().process`. "
        f"Goal ratio ≤ 1.0. OpenCV default threads here: {default_threads}."
    )
    return rows


# --- issue 16 part 1: film-like S-curve families (measured, not tuned on) -------------------------

#: family → (toe end, shoulder end) in units of 1/k from the curve's mid point (ln exposure), and the
#: per-channel slope factors and mid shifts (stops).  At the ends the slope is 4σ(1−σ) of the
#: mid-tone slope: 0.12 at 3.3/k, 0.04 at 4.5/k — all below the issue's 0.2.
S_FAMILIES = {
    "logistic, symmetric": ((-3.3, 3.3), (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)),
    "logistic, per-channel slope/shift": ((-3.3, 3.3), (0.85, 1.0, 1.2), (-0.4, 0.0, 0.3)),
    "long toe": ((-4.5, 3.0), (0.9, 1.0, 1.1), (0.2, 0.0, -0.2)),
    "long shoulder": ((-3.0, 4.5), (1.1, 1.0, 0.9), (0.0, 0.3, -0.3)),
}


def _s_family_curve(ends, k: float, mid: float):
    """(f, f⁻¹) over exposure x > 0: a logistic in u = ln x, rescaled so the ends map to 0 and 1."""
    lo, hi = ends

    def sig(t):
        return 1.0 / (1.0 + np.exp(-t))

    s_lo, s_hi = sig(lo), sig(hi)

    def f(x):
        u = np.log(np.maximum(x, 1e-300))
        return np.clip((sig(k * (u - mid)) - s_lo) / (s_hi - s_lo), 0.0, 1.0)

    def f_inv(y):
        v = np.clip(s_lo + y * (s_hi - s_lo), 1e-15, 1 - 1e-15)
        return np.exp(mid + np.log(v / (1.0 - v)) / k)

    return f, f_inv


def _table_inverse(f):
    """f⁻¹ of a monotone f on [0, 1] by a dense table (exposure in, code fraction out)."""
    xs = np.linspace(0.0, 1.0, 200001)
    ys = f(xs)

    def f_inv(y):
        return np.interp(y, ys, xs)

    return f_inv


def _power_curve(gamma: float, wiggle: float = 0.0, log_a: float = 0.0):
    """A concave digital curve on exposure x in [0, 1] (clipped above): ``x^(1/γ)`` (``log_a`` > 0:
    ``ln(1 + a x) / ln(1 + a)``), then ``y + wiggle · sin(2πy) / 2π`` (monotone for wiggle < 1), the
    few slow bends of a measured camera curve (DoRF/EMoR-like; no measured curves are available here)."""
    def f(x):
        x = np.clip(x, 0.0, 1.0)
        y = np.log1p(log_a * x) / np.log1p(log_a) if log_a > 0 else x ** (1.0 / gamma)
        return y + wiggle * np.sin(2 * np.pi * y) / (2 * np.pi)

    return f, _table_inverse(f)


#: Digital (concave) families: per-channel curves and the exposure key (mid exposure's median).
DIGITAL_FAMILIES = {
    "gamma 2.2": ([_power_curve(2.2)] * 3, 0.18),
    "concave log (ln(1+30x))": ([_power_curve(0, log_a=30.0)] * 3, 0.18),
    "measured-like (γ 2.0/2.2/2.5, bends)": (
        [_power_curve(2.0, 0.25), _power_curve(2.2, -0.2), _power_curve(2.5, 0.3)], 0.18),
}


def _u_curve(h, lo: float, hi: float, k: float, mid: float = 0.0):
    """(f, f⁻¹) of a sigmoid ``h`` in u = ln x: code fraction ``(h(k(u − mid)) − h(lo)) / (h(hi) − h(lo))``."""
    h_lo, h_hi = h(lo), h(hi)

    def f(x):
        u = np.log(np.maximum(x, 1e-300))
        return np.clip((h(np.clip(k * (u - mid), lo - 50, hi + 50)) - h_lo) / (h_hi - h_lo), 0.0, 1.0)

    ts = np.linspace(lo, hi, 200001)
    ys = (h(ts) - h_lo) / (h_hi - h_lo)

    def f_inv(y):
        return np.exp(mid + np.interp(y, ys, ts) / k)

    return f, f_inv


def _x_curve(f):
    """(f, f⁻¹) of a monotone tone curve over linear exposure (table inverse over 1e-7..1e3)."""
    xs = np.exp(np.linspace(np.log(1e-7), np.log(1e3), 400001))
    ys = f(xs)

    def f_inv(y):
        return np.interp(y, ys, xs)

    return f, f_inv


def _aces_narkowicz(x):
    x = 0.6 * x
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0) ** (1 / 2.2)


def _hable_raw(x):
    a, b, c, d, e, f = 0.15, 0.50, 0.10, 0.20, 0.02, 0.30
    return (x * (a * x + c * b) + d * e) / (x * (a * x + b) + d * f) - e / f


def _hable(x):
    return np.clip(_hable_raw(2.0 * x) / _hable_raw(11.2), 0.0, 1.0) ** (1 / 2.2)


def _srgb_oetf(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def _erf(t):
    from scipy.special import erf

    return erf(t / np.sqrt(2.0))


def _stops8(half_width: float) -> float:
    """Slope k of a sigmoid whose ends at ±half_width/k lie 4 stops either side of its mid point."""
    return half_width / (4 * np.log(2.0))


#: Held-out families (issue 16 part 1, after the parametric centre): shapes outside the logistic the
#: centre's log terms contain exactly, and tone curves of real renderers; no tuning ran on them.
#: probit: slope ratio at the ends 0.09; arctan: 0.13; Richards (σ^0.4): a logistic's asymmetric
#: cousin; ACES (Narkowicz's fit) and Hable's filmic curve, then γ 2.2; the sRGB OETF (linear toe).
HELD_OUT_FAMILIES = {
    "probit S (erf), symmetric": ([_u_curve(_erf, -2.2, 2.2, _stops8(2.2))] * 3, 1.0),
    "arctan S, per-channel slope/shift": (
        [_u_curve(np.arctan, -2.6, 2.6, _stops8(2.6) * sl, sh) for sl, sh in ((0.9, 0.2), (1.0, 0.0), (1.1, -0.2))],
        1.0),
    "Richards S (asymmetric, ν 0.4)": (
        [_u_curve(lambda t: (1.0 / (1.0 + np.exp(-t))) ** 0.4, -2.5, 4.5, 7.0 / (8 * np.log(2.0)))] * 3, 1.0),
    "ACES filmic (Narkowicz) + γ 2.2": ([_x_curve(_aces_narkowicz)] * 3, 0.18),
    "Hable filmic + γ 2.2": ([_x_curve(_hable)] * 3, 0.18),
    "sRGB OETF": ([_x_curve(_srgb_oetf)] * 3, 0.18),
}


def _family_curves(family: str):
    """(per-channel (f, f⁻¹) list, key) of a family in S_FAMILIES, DIGITAL_FAMILIES or HELD_OUT_FAMILIES."""
    if family in DIGITAL_FAMILIES:
        return DIGITAL_FAMILIES[family]
    if family in HELD_OUT_FAMILIES:
        return HELD_OUT_FAMILIES[family]
    ends, slopes, shifts = S_FAMILIES[family]
    k0 = 7.0 / (8.0 * np.log(2.0))  # the curve's useful range (ends at ±3.5/k) spans about 8 stops
    return [_s_family_curve(ends, k0 * sl, sh * np.log(2.0)) for sl, sh in zip(slopes, shifts)], 1.0


def _s_family_stack(rad, family: str, n: int = 10, stops: float = 1.0, shot=0.01, read=0.002, seed=1):
    """(codes, times, true ResponseCurve) of ``rad`` seen through the family's per-channel curves."""
    from relightviewer.hdr.response import ResponseCurve

    curves, key = _family_curves(family)
    times = bracket_times(rad, n, stops, key=key)  # S-curves: the mid exposure puts the median at the mid point
    rng = np.random.default_rng(seed)
    codes = []
    for t in times:
        x = rad * t
        x = np.maximum(x + np.sqrt(shot**2 * x + read**2) * rng.standard_normal(x.shape), 0.0)
        y = np.stack([curves[c][0](x[..., c]) for c in range(3)], axis=-1)
        codes.append(np.clip(np.rint(y * 255), 0, 255).astype(np.uint8))
    z = np.clip(np.arange(256, dtype=np.float64), 0.25, 254.75) / 255
    g = np.stack([np.log(np.maximum(curves[c][1](z), 1e-300)) for c in range(3)], axis=1)
    return codes, times, ResponseCurve(np.arange(256.0), g, 8, f"synthetic:{family}")


#: Brackets of the family table: dense, a typical AEB, the common 3-shot ±2 EV, and 3-shot ±3 EV.
FAMILY_BRACKETS = ((10, 1.0), (5, 2.0), (3, 2.0), (3, 3.0))
#: Probes the default λ rule and the weights were tuned on (at half resolution, seed 1); others are
#: marked "held out" in the table (e.g. ``--probes rooitou_park,studio_small_03,immenstadter_horn``).
TUNED_PROBES = PROBES


def s_curve_families(probes, brackets=FAMILY_BRACKETS, families=None, seed: int = 1) -> list[str]:
    """Each family through every probe and bracket, against OpenCV and the true-curve floor."""
    families = list(S_FAMILIES) + list(DIGITAL_FAMILIES) if families is None else families
    rows = [
        "| family | bracket | probe | ours | OpenCV | floor (true curve, our w) | ours / floor | ours / OpenCV |",
        "|---|---|---|---|---|---|---|---|",
    ]
    worst = {}
    for n, stops in brackets:
        for family in families:
            for name in probes:
                path = DATA / "probes" / f"{name}_1k.hdr"
                if not path.is_file():
                    continue
                rad = read_image(path).astype(np.float64)
                rad = np.maximum(rad, 1e-6 * rad.max())
                codes, times, true = _s_family_stack(rad, family, n, stops, seed=seed)
                stack = as_stack(codes, times)
                ours = merge_exposures(stack)
                floor = merge_exposures(stack, response=true)
                cv_rad, _ = opencv_hdr(codes, times)
                # the truth is the scene radiance (the per-channel mid shifts are the camera's colour
                # balance, which one scale per channel removes)
                e = [median_rel_error(r, rad) for r in (ours.radiance, cv_rad, floor.radiance)]
                rf, rc = e[0] / e[2], e[0] / e[1]
                w = worst.setdefault((family, n, stops), [0.0, 0.0])
                w[0], w[1] = max(w[0], rf), max(w[1], rc)
                tag = "" if name in TUNED_PROBES else " (held out)"
                rows.append(f"| {family} | {n} x {stops:g} EV | {name}{tag} | {e[0]:.4f} | {e[1]:.4f} | {e[2]:.4f} | "
                            f"{rf:.2f} | {rc:.2f} |")
    rows += ["", "Worst per family and bracket (goal ≤ 1.3× floor and ≤ 0.6× OpenCV):", "",
             "| family | bracket | worst ours / floor | worst ours / OpenCV |", "|---|---|---|---|"]
    rows += [f"| {f} | {n} x {st:g} EV | {w[0]:.2f} | {w[1]:.2f} |" for (f, n, st), w in worst.items()]
    return rows


OPENCV_SCRIPT = """\
import sys
import cv2
import numpy as np
folder, out = sys.argv[1], sys.argv[2]
names, times = [], []
for line in open(folder + "/image_list.txt"):
    if line.strip() and not line.startswith("#"):
        name, t = line.split()[:2]
        names.append(name)
        times.append(float(t))
images = [cv2.imread(folder + "/" + n) for n in names]
t = np.asarray(times, dtype=np.float32)
response = cv2.createCalibrateDebevec().process(images, t)
radiance = cv2.createMergeDebevec().process(images, t, response)
assert cv2.imwrite(out, radiance)
"""


def _process_stack(folder: Path) -> list[Path]:
    """8 exposures of 1024x384 (rows 64..447 of kiara_1_dawn through the S-curve), PNG + list file."""
    from relightviewer.hdr.synthetic import write_stack

    rad = read_image(DATA / "probes" / "kiara_1_dawn_1k.hdr").astype(np.float64)[64:448]
    rad = np.maximum(rad, 1e-6 * rad.max())
    st = make_stack(rad, bracket_times(rad, 8, 1.0), "s-curve", seed=3)
    return write_stack(folder, st)


def _run_timed(cmd, cwd, env) -> tuple[float, float]:
    """(wall seconds, CPU seconds: user + system of the child)."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def process_timing(pairs: int, baseline: Path | None = None) -> list[str]:
    """Whole processes: ``relightviewer hdr merge`` vs the OpenCV script, paired and alternating."""
    rows = [
        "| contender | bytecode cache | wall median (s) | wall min (s) | wall ratio to OpenCV (median of pairs) "
        "| CPU median (s) | CPU ratio (median of pairs) | pairs |",
        "|---|---|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        folder = tmp / "stack"
        folder.mkdir()
        paths = _process_stack(folder)
        script = tmp / "opencv_merge.py"
        script.write_text(OPENCV_SCRIPT)
        env = dict(_CHILD_ENV)
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")
        nocache = dict(_CHILD_ENV, PYTHONDONTWRITEBYTECODE="1")
        cv = [sys.executable, str(script), str(folder), str(tmp / "cv.hdr")]

        def ours(out):
            return [sys.executable, "-m", "relightviewer", "hdr", "merge", *map(str, paths), "--times",
                    str(folder / "image_list.txt"), "-q", "-o", str(tmp / out)]

        contenders = [("relightviewer (this checkout)", ours("ours.hdr"), ROOT, env, "yes")]
        if baseline is not None:
            contenders.append((f"relightviewer ({baseline.name})", ours("base.hdr"), baseline, env, "yes"))
        contenders.append(("relightviewer (this checkout)", ours("ours2.hdr"), ROOT, nocache, "no"))
        for _, cmd, cwd, e, _ in contenders:  # warm-up: fills the bytecode cache and the file cache
            _run_timed(cmd, cwd, e)
        _run_timed(cv, ROOT, env)
        for label, cmd, cwd, e, cache in contenders:
            t_us, t_cv = [], []
            for k in range(pairs):
                if k % 2 == 0:
                    t_us.append(_run_timed(cmd, cwd, e))
                    t_cv.append(_run_timed(cv, ROOT, env))
                else:
                    t_cv.append(_run_timed(cv, ROOT, env))
                    t_us.append(_run_timed(cmd, cwd, e))
            (w_us, c_us), (w_cv, c_cv) = (np.array(t).T for t in (t_us, t_cv))
            ratio, cratio = np.median(w_us / w_cv), np.median(c_us / c_cv)
            rows.append(f"| {label} | {cache} | {np.median(w_us):.3f} | {w_us.min():.3f} | {ratio:.2f} | "
                        f"{np.median(c_us):.3f} | {cratio:.2f} | {pairs} |")
            rows.append(f"| OpenCV script (paired with the row above) | yes | {np.median(w_cv):.3f} | {w_cv.min():.3f} "
                        f"| 1 | {np.median(c_cv):.3f} | 1 | {pairs} |")
    rows.append("")
    rows.append("Each pair runs both processes back to back (order alternating); a ratio is the median over "
                "pairs of ours / OpenCV's. CPU = user + system time of the child (OpenCV runs 2 threads). "
                "Goal (issue 16): wall ratio ≤ 1.0 with the bytecode cache.")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="one probe, fewer repeats")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--process-only", action="store_true", help="only the whole-process comparison")
    ap.add_argument("--s-families-only", action="store_true",
                    help="only the curve-family table (S-curves and digital curves; issue 16 part 1)")
    ap.add_argument("--seed", type=int, default=1, help="--s-families-only: noise seed")
    ap.add_argument("--probes", help="--s-families-only: comma-separated probe names (default: the four usual)")
    ap.add_argument("--brackets", help="--s-families-only: e.g. 5x2,3x2,4x1.5 (default 10x1,5x2,3x2,3x3)")
    ap.add_argument("--families", choices=("tuned", "held-out", "all"), default="tuned",
                    help="--s-families-only: the S/digital families (tuned), the held-out shapes, or both")
    ap.add_argument("--pairs", type=int, default=9, help="whole-process pairs (at least 5)")
    ap.add_argument("--baseline", type=Path, help="a checkout of another revision to time as well")
    args = ap.parse_args(argv)
    if args.pairs < 5:
        ap.error("--pairs must be at least 5")
    if not DATA.is_dir():
        print(f"shared data not found at {DATA}; nothing to benchmark")
        return 1
    warnings.simplefilter("ignore")
    import cv2

    default_threads = cv2.getNumThreads()

    print(f"# HDR benchmark ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, OpenCV {cv2.__version__}, "
          f"numpy {np.__version__})\n")
    if args.s_families_only:
        print("## Curve families (issue 16 part 1; 8 bit, 1 % shot + 0.2 % read noise)\n")
        probes = args.probes.split(",") if args.probes else (PROBES[:1] if args.quick else PROBES)
        try:
            brackets = (tuple((int(b.split("x")[0]), float(b.split("x")[1])) for b in args.brackets.split(","))
                        if args.brackets else FAMILY_BRACKETS)
        except (ValueError, IndexError):
            ap.error(f"--brackets: expected e.g. 5x2,3x2, got {args.brackets!r}")
        print(f"seed {args.seed}\n")
        fams = {"tuned": list(S_FAMILIES) + list(DIGITAL_FAMILIES), "held-out": list(HELD_OUT_FAMILIES),
                "all": list(S_FAMILIES) + list(DIGITAL_FAMILIES) + list(HELD_OUT_FAMILIES)}[args.families]
        print(f"families: {args.families}\n")
        print("\n".join(s_curve_families(probes, brackets, families=fams, seed=args.seed)))
        return 0
    print("## Whole process: `hdr merge` of 8 x 1024x384 vs an OpenCV script\n")
    print("\n".join(process_timing(args.pairs, args.baseline)))
    print(f"\nLoad average at the end: {', '.join(f'{v:.1f}' for v in os.getloadavg())} (2 cores).\n")
    if args.process_only:
        return 0
    print("## Accuracy on synthetic stacks (10 exposures, 1 stop apart, 8 bit, 1 % shot + 0.2 % read noise)\n")
    print("\n".join(accuracy(PROBES[:1] if args.quick else PROBES, CURVES)))
    print("\n### Noisier camera (3 % shot + 1 % read noise)\n")
    print("\n".join(accuracy(PROBES[:1], CURVES, shot=0.03, read=0.01)))
    print("\n### Robertson 2003 and 16-bit input (same noise as the first table)\n")
    print("\n".join(robertson_and_16bit(PROBES[0], CURVES)))
    print("\n## Time of response recovery + merge\n")
    print("\n".join(timing(2 if args.quick else args.repeats, default_threads)))
    print("\nDebevec's memorial stack is not available here: no comparison with his published radiance map.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
