"""Robust detection of a fisheye image circle from radial rim edges.

Real dual-fisheye frames (Samsung Gear 360, Ricoh Theta) are hard for a threshold-and-bounding-box
detector: the circles run past the frame edges, lens flare spills outside them, and dark scenery
(a photographer's black shirt) touches the rim.  This detector instead walks ``n_rays`` rays out
from an expected centre and, on each ray, takes the **outermost strong falling edge** — a step
from the image to the dark outside that stays dark for several pixels.  Rays that reach the frame
edge while still bright (the circle is cropped there, or flare runs off the frame) are rejected.
A circle is fitted to the edge points by RANSAC on 3-point Kåsa fits, then refined geometrically
(Gauss–Newton on the orthogonal distances, iteratively reweighted with Tukey's biweight).

The rim found is the outer edge of the lens's image circle (on the Gear 360 the thin bright ring
the front element throws around the picture), at sub-pixel precision: the half-way crossing
between the inside and outside levels next to the steepest descent.

References
----------
M. A. Fischler and R. C. Bolles, "Random sample consensus", Comm. ACM 24(6), 1981.
I. Kåsa, "A circle fitting procedure and its error analysis", IEEE Trans. Instrum. Meas. 1976.
N. Chernov, *Circular and Linear Regression: Fitting Circles and Lines by Least Squares*, 2010
(geometric fit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from relightviewer.errors import InputError, OptionError

__all__ = ["CircleFit", "rim_edges", "fit_circle_robust", "detect_circle_rays"]


@dataclass(frozen=True)
class CircleFit:
    """A detected image circle and how much to trust it.

    Attributes
    ----------
    cx, cy, radius : float
        Centre (pixel-index coordinates) and radius (pixels).
    inliers : float
        Fraction of the rays with a rim edge whose edge lies on the circle (within ``tol``).
    coverage : float
        Fraction of 36 angular sectors of 10° holding at least one inlier (1 = the whole rim seen).
    rms : float
        RMS orthogonal distance of the inliers to the circle, pixels.
    rays_used, rays_total : int
        Rays with a rim edge, and rays cast.
    """

    cx: float
    cy: float
    radius: float
    inliers: float
    coverage: float
    rms: float
    rays_used: int
    rays_total: int

    @property
    def confident(self) -> bool:
        """Enough of the rim seen, mostly on one circle (≥ 25 % coverage, ≥ 50 % inliers, ≥ 24 rays)."""
        return self.coverage >= 0.25 and self.inliers >= 0.5 and self.inliers * self.rays_used >= 24

    def describe(self) -> str:
        return (
            f"({self.cx:.1f}, {self.cy:.1f}) r={self.radius:.1f}: {self.inliers:.0%} of "
            f"{self.rays_used}/{self.rays_total} rim rays on the circle, rim coverage {self.coverage:.0%}, "
            f"rms {self.rms:.2f} px"
        )


def _levels(lum: np.ndarray) -> tuple[float, float]:
    """(dark, bright): the frame's dark level (2nd percentile) and the median of its central disk."""
    h, w = lum.shape
    yy, xx = np.mgrid[0:h, 0:w]
    centre = lum[(xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2 < (0.3 * min(h, w)) ** 2]
    return float(np.percentile(lum, 2)), float(np.median(centre))


def rim_edges(
    lum: np.ndarray,
    centre: tuple[float, float],
    n_rays: int = 720,
    threshold: float | None = None,
    r_min: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Outermost falling rim edge on each of ``n_rays`` rays from ``centre``.

    Parameters
    ----------
    lum : (H, W) float array
        Luminance (any scale; LDR codes or linear radiance).
    centre : (cx, cy)
        Expected circle centre; it only has to lie well inside the circle.
    threshold : float, optional
        "Dark" level: the outside of the rim must average below it.  Default: 10 % of the way
        from the frame's dark level (2nd percentile) to the median of its central disk.
    r_min : float, optional
        Rays start here (pixels); default 0.3 × half the shorter side.

    Returns
    -------
    angles : (n_rays,) float64
        Ray angles in radians, counter-clockwise from +x with y pointing up.
    radius : (n_rays,) float64
        Sub-pixel distance of the rim edge from ``centre``; NaN where the ray has no rim edge
        or reaches the frame edge while still bright.
    """
    from scipy.ndimage import gaussian_filter, map_coordinates

    lum = np.asarray(lum, dtype=np.float32)
    h, w = lum.shape
    cx0, cy0 = float(centre[0]), float(centre[1])
    dark, bright = _levels(lum)
    if threshold is None:
        if not bright > dark:
            raise InputError("the centre is not brighter than the frame's dark level")
        threshold = math.sqrt(max(dark, 0.02 * bright) * bright)
    step = 0.5  # samples per pixel: 2
    scale = min(h, w) / 1280.0
    sigma = max(0.7, 1.5 * scale)
    blurred = gaussian_filter(lum, sigma, mode="nearest")
    r0 = 0.3 * min(h, w) / 2.0 if r_min is None else float(r_min)
    r1 = math.hypot(max(cx0, w - 1 - cx0), max(cy0, h - 1 - cy0))
    rs = np.arange(r0, r1 + step, step)
    ang = np.arange(n_rays) * (2.0 * math.pi / n_rays)
    xs = cx0 + np.cos(ang)[:, None] * rs[None, :]
    ys = cy0 - np.sin(ang)[:, None] * rs[None, :]
    inside = (xs >= 0) & (xs <= w - 1) & (ys >= 0) & (ys <= h - 1)
    prof = map_coordinates(blurred, [ys.ravel(), xs.ravel()], order=1, mode="nearest").reshape(xs.shape)
    prof = np.where(inside, prof, np.nan).astype(np.float64)
    n = rs.size
    # windows (in samples) on either side of a candidate edge: from a0 to a1 pixels away
    a0 = max(2, int(round(4 * scale / step)))
    a1 = max(a0 + 4, int(round(12 * scale / step)))
    result = np.full(n_rays, np.nan)
    if n <= 2 * a1 + 2:
        return ang, result
    csum = np.concatenate([np.zeros((n_rays, 1)), np.cumsum(prof, axis=1)], axis=1)
    idx = np.arange(a1, n - a1)
    inner = (csum[:, idx - a0 + 1] - csum[:, idx - a1 + 1]) / (a1 - a0)
    outer = (csum[:, idx + a1] - csum[:, idx + a0]) / (a1 - a0)
    cand = (outer < threshold) & (inner > np.maximum(2.0 * outer, threshold))  # NaN compares False
    # a ray ending bright on the frame edge cannot tell the rim from a cropped circle or flare
    last = inside.sum(axis=1) - 1
    tail = np.array([np.nanmean(prof[i, max(last[i] - a0, 0) : last[i] + 1]) if last[i] >= 0 else np.nan
                     for i in range(n_rays)])
    ends_bright = (tail >= 1.5 * threshold) & (last < n - 1)
    has = cand.any(axis=1) & ~ends_bright & (last >= 0)
    rows = np.flatnonzero(has)
    if rows.size == 0:
        return ang, result
    j = idx[n - 2 * a1 - 1 - np.argmax(cand[rows, ::-1], axis=1)]  # outermost candidate
    # steepest descent from a1 samples inside to a0 outside the candidate, then the half-level
    # crossing next to it
    # (the outermost sample at least half as steep as the steepest, then its local minimum)
    pos = np.clip(j[:, None] + np.arange(-a1, a0 + 1)[None, :], 1, n - 2)
    g = prof[rows[:, None], pos + 1] - prof[rows[:, None], pos - 1]
    g = np.where(np.isfinite(g), g, 0.0)
    steep = g <= 0.5 * g.min(axis=1, keepdims=True)
    m = g.shape[1] - 1 - np.argmax(steep[:, ::-1], axis=1)
    near = np.clip(m[:, None] + np.arange(-2, 3)[None, :], 0, g.shape[1] - 1)
    m = near[np.arange(rows.size), np.argmin(g[np.arange(rows.size)[:, None], near], axis=1)]
    k = pos[np.arange(rows.size), m]
    lo_level = np.nanmedian(prof[rows[:, None], np.clip(k[:, None] + np.arange(a0, a1)[None, :], 0, n - 1)], axis=1)
    hi_level = np.nanmedian(prof[rows[:, None], np.clip(k[:, None] - np.arange(a0, a1)[None, :], 0, n - 1)], axis=1)
    half = 0.5 * (lo_level + hi_level)
    offs = np.arange(-a0, a0 + 1)
    win = np.clip(k[:, None] + offs[None, :], 0, n - 1)
    seg = prof[rows[:, None], win]
    below = np.where(np.isfinite(seg), seg < half[:, None], True)
    # first sample of the window below half-level, the one before it is above
    first = np.argmax(below, axis=1)
    ok = (first > 0) & below[np.arange(rows.size), first]
    first = np.maximum(first, 1)
    p0 = seg[np.arange(rows.size), first - 1]
    p1 = seg[np.arange(rows.size), first]
    frac = np.where(p0 > p1, (p0 - half) / np.where(p0 > p1, p0 - p1, 1.0), 0.5)
    samp = win[np.arange(rows.size), first - 1] + np.clip(frac, 0.0, 1.0)
    edge = np.where(ok, r0 + samp * step, rs[k])
    result[rows] = edge
    return ang, result


def _kasa(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    (d, e, f), *_ = np.linalg.lstsq(a, -(x * x + y * y), rcond=None)
    cx, cy = -d / 2.0, -e / 2.0
    return float(cx), float(cy), float(math.sqrt(max(cx * cx + cy * cy - f, 0.0)))


def fit_circle_robust(
    x: np.ndarray, y: np.ndarray, tol: float, iterations: int = 400, seed: int = 0
) -> tuple[float, float, float, np.ndarray]:
    """RANSAC + geometric IRLS circle fit.

    Parameters
    ----------
    x, y : (N,) float arrays, N ≥ 3
        Rim points.
    tol : float
        Inlier distance for RANSAC (pixels).
    iterations, seed
        RANSAC draws (3 points each) and the seed of the generator (the fit is deterministic).

    Returns
    -------
    (cx, cy, r, residuals) : the circle and the signed orthogonal distances ``|p − c| − r`` (N,).
    """
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    n = x.size
    if n < 3:
        raise InputError(f"a circle needs at least 3 rim points, got {n}")
    rng = np.random.default_rng(seed)
    s = np.stack([rng.choice(n, 3, replace=False) for _ in range(iterations)])
    # vectorised 3-point circles (circumcentres)
    ax, ay, bx, by, qx, qy = x[s[:, 0]], y[s[:, 0]], x[s[:, 1]], y[s[:, 1]], x[s[:, 2]], y[s[:, 2]]
    dd = 2.0 * (ax * (by - qy) + bx * (qy - ay) + qx * (ay - by))
    good = np.abs(dd) > 1e-9
    dd = np.where(good, dd, 1.0)
    a2, b2, q2 = ax * ax + ay * ay, bx * bx + by * by, qx * qx + qy * qy
    ux = (a2 * (by - qy) + b2 * (qy - ay) + q2 * (ay - by)) / dd
    uy = (a2 * (qx - bx) + b2 * (ax - qx) + q2 * (bx - ax)) / dd
    ur = np.hypot(ax - ux, ay - uy)
    counts = np.zeros(iterations, dtype=np.int64)
    for i0 in range(0, iterations, 64):  # (64, N) blocks
        sl = slice(i0, i0 + 64)
        dist = np.abs(np.hypot(x[None, :] - ux[sl, None], y[None, :] - uy[sl, None]) - ur[sl, None])
        counts[sl] = (dist < tol).sum(axis=1)
    counts[~good] = -1
    b = int(np.argmax(counts))
    inl = np.abs(np.hypot(x - ux[b], y - uy[b]) - ur[b]) < tol
    cx, cy, r = _kasa(x[inl], y[inl]) if inl.sum() >= 3 else (ux[b], uy[b], ur[b])
    for _ in range(30):  # Gauss–Newton on orthogonal distances, Tukey biweight
        d = np.maximum(np.hypot(x - cx, y - cy), 1e-9)
        res = d - r
        core = np.abs(res) < 2.0 * tol
        mad = 1.4826 * float(np.median(np.abs(res[core]))) if core.any() else tol
        c = 4.685 * max(mad, 0.1 * tol)
        wt = np.where(np.abs(res) < c, (1.0 - (res / c) ** 2) ** 2, 0.0)
        if (wt > 0).sum() < 3:
            break
        sw = np.sqrt(wt)
        jac = np.stack([-(x - cx) / d, -(y - cy) / d, -np.ones_like(x)], axis=1)
        delta, *_ = np.linalg.lstsq(jac * sw[:, None], -res * sw, rcond=None)
        cx, cy, r = cx + delta[0], cy + delta[1], r + delta[2]
        if np.abs(delta).max() < 1e-5:
            break
    return float(cx), float(cy), float(r), np.hypot(x - cx, y - cy) - r


def detect_circle_rays(
    image,
    centre: tuple[float, float] | None = None,
    n_rays: int = 720,
    threshold: float | None = None,
    name: str = "image",
) -> CircleFit:
    """Find a fisheye image circle from rim edges along rays (see the module notes).

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
    centre : (cx, cy), optional
        Expected centre; default the frame centre.
    n_rays : int
        Rays cast (720 = every half degree).
    threshold : float, optional
        Dark level the outside of the rim stays below (see :func:`rim_edges`).
    name : str
        For error messages.

    Returns
    -------
    CircleFit
        Check :attr:`CircleFit.confident` before trusting it.

    Raises
    ------
    InputError
        When the image is too small, uniformly dark, or fewer than 8 rays find a rim.
    """
    a = np.asarray(image, dtype=np.float32)
    lum = a.mean(axis=-1) if a.ndim == 3 else a
    h, w = lum.shape
    if h < 16 or w < 16:
        raise InputError(f"{name}: {w}×{h} is too small to find a fisheye circle in")
    if centre is None:
        centre = ((w - 1) / 2.0, (h - 1) / 2.0)
    # The rim criterion depends on the tone scale: try the values as given and sRGB-encoded
    # (linear radiance looks like display codes then), keep the first confident circle.
    peak = float(np.percentile(lum, 99.9))
    scales = [lum]
    if threshold is None and peak > 0:
        v = np.clip(lum / np.float32(peak), 0.0, 1.0)
        scales.append(np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1.0 / 2.4) - 0.055).astype(np.float32))
    fits, errors = [], []
    for lm in scales:
        try:
            fits.append(_fit_rays(lm, centre, n_rays, threshold))
        except InputError as exc:
            errors.append(str(exc))
    if not fits:
        raise OptionError(f"{name}: cannot find a fisheye image circle ({errors[0]}); give {{circle}} CX,CY,R",
                          circle="the image circle")
    confident = [f for f in fits if f.confident]
    return confident[0] if confident else max(fits, key=lambda f: f.inliers * f.coverage)


def _fit_rays(lum, centre, n_rays, threshold) -> CircleFit:
    ang, rad = rim_edges(lum, centre, n_rays, threshold)
    ok = np.isfinite(rad)
    if ok.sum() < 8:
        raise InputError(f"only {int(ok.sum())} of {n_rays} rays end in a dark outside")
    x = centre[0] + rad[ok] * np.cos(ang[ok])
    y = centre[1] - rad[ok] * np.sin(ang[ok])
    tol = max(1.0, 0.004 * float(np.median(rad[ok])))
    cx, cy, r, res = fit_circle_robust(x, y, tol)
    inl = np.abs(res) < tol
    sectors = np.unique((np.degrees(np.arctan2(-(y[inl] - cy), x[inl] - cx)) % 360.0 // 10.0).astype(int))
    return CircleFit(
        cx=cx,
        cy=cy,
        radius=r,
        inliers=float(inl.mean()),
        coverage=sectors.size / 36.0,
        rms=float(np.sqrt(np.mean(res[inl] ** 2))) if inl.any() else float("inf"),
        rays_used=int(ok.sum()),
        rays_total=n_rays,
    )
