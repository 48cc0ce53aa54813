"""Two 180°+ fisheye images → one 360° lat-long light probe.

The pipeline of the thesis, automated: find each image circle, map every output lat-long pixel
straight into both fisheyes through the lens model (no intermediate polar images), equalise the
lenses' colour in the overlap, optionally refine the back lens's rotation by minimising the
difference in the overlap band, and blend the two halves with a feathered seam.

Conventions (shared/DESIGN.md): the FRONT lens looks along −Z with image right = +X and image up
= +Y; the BACK lens is the camera turned 180° about the vertical axis (looks along +Z, image right
= −X, up = +Y).  θ is the angle from the optical axis; the image circle of radius R pixels holds
the lens's whole field of view:

- equidistant: ``r = R θ / (fov/2)``,
- equisolid: ``r = R sin(θ/2) / sin(fov/4)``.

Image circles are found from their rim (:mod:`relightviewer.probe.fisheye_circle`: outermost
falling edge on rays from the expected centre, RANSAC + geometric fit), which copes with circles
that run past the frame and with flare outside them.  The field of view is the angle the
detected rim spans: a real lens's rim (with its bright ring) lies a few degrees past its nominal
field of view (Samsung Gear 360: ≈ 202° for the rim against the nominal 194–195°).

Pixel coordinates here are pixel *indices*: the centre of pixel ``(row i, column j)`` is
``(x, y) = (j, i)``, as an image viewer reports them.

References
----------
T. Ho and M. Budagavi, "Dual-fisheye lens stitching for 360-degree imaging", ICASSP 2017
(arXiv:1708.08988).
K. Kanatani, "Calibration of ultrawide fisheye lens cameras by eigenvalue minimization", 2013
(the lens models).
I. Kåsa, "A circle fitting procedure and its error analysis", IEEE Trans. Instrum. Meas. 1976.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from relightviewer.errors import InputError, OptionError, ShapeMismatchError
from relightviewer.probe.convert import _check_image, _cv2_remap, sample_probe
from relightviewer.probe.rotation import rotate_directions, rotation_matrix
from relightviewer.progress import ProgressFn, report

__all__ = [
    "LENS_MODELS",
    "FisheyeLens",
    "StitchReport",
    "lens_radius",
    "lens_angle",
    "detect_circle",
    "detect_dual_circles",
    "split_dual",
    "fisheye_pixels",
    "render_fisheye",
    "stitch_fisheyes",
    "stitch_dual_fisheye",
    "BACK_BASE",
    "SEAM_MAX_ELEVATION",
]

#: Lens projections r = f(θ) understood by :class:`FisheyeLens`.
LENS_MODELS = ("equidistant", "equisolid")

#: Orientation of the back lens before refinement: 180° about +Y.
BACK_BASE = rotation_matrix(180.0, 0.0, 0.0)


def lens_radius(theta: np.ndarray, model: str, fov_deg: float, radius: float) -> np.ndarray:
    """Image radius in pixels of rays at ``theta`` (radians from the optical axis)."""
    h = math.radians(fov_deg) / 2.0
    if model == "equidistant":
        return radius * np.asarray(theta) / h
    if model == "equisolid":
        return radius * np.sin(np.asarray(theta) / 2.0) / math.sin(h / 2.0)
    raise InputError(f"unknown fisheye lens model {model!r}; use {' or '.join(LENS_MODELS)}")


def lens_angle(r: np.ndarray, model: str, fov_deg: float, radius: float) -> np.ndarray:
    """Inverse of :func:`lens_radius`: angle from the axis (radians) of image radius ``r``."""
    h = math.radians(fov_deg) / 2.0
    if model == "equidistant":
        return np.asarray(r) / radius * h
    if model == "equisolid":
        return 2.0 * np.arcsin(np.clip(np.asarray(r) / radius * math.sin(h / 2.0), -1.0, 1.0))
    raise InputError(f"unknown fisheye lens model {model!r}; use {' or '.join(LENS_MODELS)}")


@dataclass(frozen=True)
class FisheyeLens:
    """One fisheye image's geometry.

    Attributes
    ----------
    cx, cy : float
        Circle centre in pixel-index coordinates.
    radius : float
        Circle radius in pixels (the rim is at θ = fov/2).
    fov : float
        Field of view in degrees (≥ 180 for stitching; real lenses 185–200).
    model : {"equidistant", "equisolid"}
    rotation : (3, 3) array
        Lens frame → world: a lens-frame direction ``l`` looks along ``rotation @ l``.  Identity
        for the FRONT lens, :data:`BACK_BASE` for the BACK lens.
    """

    cx: float
    cy: float
    radius: float
    fov: float = 194.0
    model: str = "equidistant"
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self):
        if self.model not in LENS_MODELS:
            raise InputError(f"unknown fisheye lens model {self.model!r}; use {' or '.join(LENS_MODELS)}")
        if not (0.0 < self.fov <= 360.0):
            raise InputError(f"fisheye field of view must be in (0, 360] degrees, not {self.fov}")
        if not self.radius > 0:
            raise InputError(f"fisheye circle radius must be positive, not {self.radius}")
        if self.model == "equisolid" and self.fov >= 360.0:
            raise InputError("an equisolid lens cannot cover 360°")

    @property
    def half_fov(self) -> float:
        """Half the field of view in radians."""
        return math.radians(self.fov) / 2.0

    def rotated(self, yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> FisheyeLens:
        """The same lens turned by a lens-frame correction (degrees)."""
        return replace(self, rotation=np.asarray(self.rotation) @ rotation_matrix(yaw, pitch, roll))


@dataclass
class StitchReport:
    """What :func:`stitch_fisheyes` measured.

    front, back : the lenses used (back with the refined rotation)
    correction : (yaw, pitch, roll) degrees applied to the back lens on top of its start value
    residual_before, residual_after : mean absolute log-luminance difference of the two lenses
        in the overlap band (after removing the median), before and after refinement
    gains_front, gains_back : per-channel colour gains applied to each lens
    band_deg : the blend band's full width in degrees
    overlap_samples : number of overlap samples the residual was measured on
    circle_sources : how each circle was found: "given", "detected" or "nominal"
    filled_fraction : fraction of output pixels outside both lenses' weighted (usable) circles,
        filled from whichever lens still sees them (the rim margin included)
    """

    front: FisheyeLens
    back: FisheyeLens
    correction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    residual_before: float = float("nan")
    residual_after: float = float("nan")
    gains_front: tuple[float, float, float] = (1.0, 1.0, 1.0)
    gains_back: tuple[float, float, float] = (1.0, 1.0, 1.0)
    band_deg: float = 0.0
    overlap_samples: int = 0
    circle_sources: tuple[str, str] = ("given", "given")
    filled_fraction: float = 0.0

    def summary(self) -> str:
        f, b = self.front, self.back
        return (
            f"circles {'/'.join(self.circle_sources)}: "
            f"front ({f.cx:.1f}, {f.cy:.1f}) r={f.radius:.1f}; back ({b.cx:.1f}, {b.cy:.1f}) "
            f"r={b.radius:.1f}; {f.model} {f.fov:g}°/{b.fov:g}°; back correction yaw {self.correction[0]:+.2f}° "
            f"pitch {self.correction[1]:+.2f}° roll {self.correction[2]:+.2f}°; seam residual (mean |Δ log "
            f"luminance|) {self.residual_before:.4f} -> {self.residual_after:.4f} on {self.overlap_samples} "
            f"samples; colour gains front {tuple(round(g, 3) for g in self.gains_front)} back "
            f"{tuple(round(g, 3) for g in self.gains_back)}; blend band {self.band_deg:.1f}°"
            + (f"; {self.filled_fraction:.2%} of the output filled from the lens rims" if self.filled_fraction else "")
        )


# ----------------------------------------------------------------------------------------------
# Circle detection
# ----------------------------------------------------------------------------------------------


def _fit_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Kåsa algebraic circle fit ``x² + y² + D x + E y + F = 0`` (least squares)."""
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    b = -(x * x + y * y)
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy = -d / 2.0, -e / 2.0
    r2 = cx * cx + cy * cy - f
    return float(cx), float(cy), float(math.sqrt(max(r2, 0.0)))


def _subpixel_edge(lum: np.ndarray, lines: np.ndarray, idx: np.ndarray, step: int, axis: int) -> np.ndarray:
    """Sub-pixel rim position along rows (``axis=1``) or columns (``axis=0``).

    ``idx`` is the first pixel above the threshold walking inwards by ``step``; the rim is where
    the profile crosses half-way between the level 3 pixels outside and 3 pixels inside (on a
    sensor, the pixel whose centre is on the rim is half covered).  Falls back to the pixel edge
    when the profile is not monotonic enough to interpolate.
    """
    n = lum.shape[axis]
    offs = np.arange(-3, 4) * step
    pos = np.clip(idx[:, None] + offs[None, :], 0, n - 1)
    prof = lum[lines[:, None], pos] if axis == 1 else lum[pos, lines[:, None]]
    lo = prof[:, 0]
    hi = np.median(prof[:, 4:], axis=1)
    half = 0.5 * (lo + hi)
    above = prof >= half[:, None]
    k = np.argmax(above, axis=1)  # first sample at or above half
    fallback = idx - 0.5 * step
    ok = (k > 0) & (hi > lo)
    k = np.maximum(k, 1)
    p0 = prof[np.arange(prof.shape[0]), k - 1]
    p1 = prof[np.arange(prof.shape[0]), k]
    frac = np.where(p1 > p0, (half - p0) / np.where(p1 > p0, p1 - p0, 1.0), 0.5)
    edge = idx + (k - 1 - 3 + np.clip(frac, 0.0, 1.0)) * step
    return np.where(ok, edge, fallback).astype(np.float64)


def detect_circle(image, threshold: float | None = None, name: str = "image", with_quality: bool = False):
    """Centre and radius ``(cx, cy, r)`` of the bright image circle of a fisheye photo.

    The outermost pixels above ``threshold`` on every row and column are the rim; points on the
    frame border (a circle cropped by the sensor) are dropped, a Kåsa circle is fitted and points
    far inside it (dark scenery at the rim) are trimmed over a few rounds.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
    threshold : float, optional
        Luminance threshold; default: 10 % of the way from the frame corners' level to the
        median level inside the frame's central disk.
    name : str
        For error messages.

    with_quality : bool
        Also return the fraction of rim points within max(2 px, 0.5 % of r) of the circle.

    Returns
    -------
    (cx, cy, r) : floats, pixel-index coordinates and pixels (``(cx, cy, r, inliers)`` with
        ``with_quality``).
    """
    a = np.asarray(image, dtype=np.float32)
    lum = a.mean(axis=-1) if a.ndim == 3 else a
    h, w = lum.shape
    if h < 8 or w < 8:
        raise InputError(f"{name}: {w}×{h} is too small to find a fisheye circle in")
    if threshold is None:
        k = max(2, min(h, w) // 20)
        corners = np.concatenate(
            [lum[:k, :k].ravel(), lum[:k, -k:].ravel(), lum[-k:, :k].ravel(), lum[-k:, -k:].ravel()]
        )
        yy, xx = np.mgrid[0:h, 0:w]
        centre = lum[(xx - w / 2) ** 2 + (yy - h / 2) ** 2 < (0.3 * min(h, w)) ** 2]
        lo, hi = float(np.percentile(corners, 99)), float(np.median(centre))
        if not hi > lo:
            raise OptionError(
                f"{name}: cannot find a fisheye image circle (the centre is not brighter than the corners); "
                "give {circle} CX,CY,R", circle="the image circle"
            )
        threshold = lo + 0.1 * (hi - lo)
    mask = lum > threshold
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size < 8:
        raise InputError(f"{name}: no fisheye image circle above the threshold {threshold:.4g}")
    xs, ys = [], []
    first = np.argmax(mask[rows], axis=1)
    last = w - 1 - np.argmax(mask[rows, ::-1], axis=1)
    for idx, step, keep in ((first, 1, first > 0), (last, -1, last < w - 1)):
        xs.append(_subpixel_edge(lum, rows[keep], idx[keep], step, axis=1))
        ys.append(rows[keep].astype(float))
    cols = np.flatnonzero(mask.any(axis=0))
    top = np.argmax(mask[:, cols], axis=0)
    bottom = h - 1 - np.argmax(mask[::-1, cols], axis=0)
    for idx, step, keep in ((top, 1, top > 0), (bottom, -1, bottom < h - 1)):
        ys.append(_subpixel_edge(lum, cols[keep], idx[keep], step, axis=0))
        xs.append(cols[keep].astype(float))
    x = np.concatenate(xs).astype(np.float64)
    y = np.concatenate(ys).astype(np.float64)
    good = np.isfinite(x) & np.isfinite(y)
    x, y = x[good], y[good]
    if x.size < 8:
        raise OptionError(f"{name}: the fisheye circle fills the frame; give {{circle}} CX,CY,R",
                          circle="the image circle")
    keep = np.ones(x.size, dtype=bool)
    cx, cy, r = _fit_circle(x, y)
    for _ in range(6):
        res = np.hypot(x - cx, y - cy) - r
        mad = float(np.median(np.abs(res[keep] - np.median(res[keep])))) + 1e-9
        new = np.abs(res) < max(1.5, 3.0 * 1.4826 * mad)
        if new.sum() < 8 or np.array_equal(new, keep):
            break
        keep = new
        cx, cy, r = _fit_circle(x[keep], y[keep])
    if with_quality:
        res = np.abs(np.hypot(x - cx, y - cy) - r)
        return cx, cy, r, float(np.mean(res < max(2.0, 0.005 * r)))
    return cx, cy, r


def _find_circle(image, name: str) -> tuple[float, float, float]:
    """The ray/RANSAC detector when it is confident, else the row/column rim detector."""
    from relightviewer.probe.fisheye_circle import detect_circle_rays

    try:
        fit = detect_circle_rays(image, name=name)
    except InputError:
        fit = None
    if fit is not None and fit.confident:
        return fit.cx, fit.cy, fit.radius
    return detect_circle(image, name=name)


def split_dual(frame) -> tuple[np.ndarray, np.ndarray, int]:
    """Split a dual-fisheye frame (two circles side by side) into ``(left, right, x_offset)``."""
    a = np.asarray(frame)
    if a.ndim != 3 or a.shape[1] < 2 * 8:
        raise ShapeMismatchError(f"a dual-fisheye frame must be (H, W, 3) with two circles side by side, not {a.shape}")
    half = a.shape[1] // 2
    return a[:, :half], a[:, half : 2 * half], half


def detect_dual_circles(frame, threshold: float | None = None, name: str = "frame", with_fits: bool = False):
    """Circles of the left and right halves of a dual-fisheye frame, in frame coordinates.

    Each half's circle is found from rim edges along rays from the half's centre
    (:func:`relightviewer.probe.fisheye_circle.detect_circle_rays`: outermost falling edge per
    ray, rays ending bright on the frame edge rejected, RANSAC + geometric fit), which copes with
    circles that run past the frame and with flare outside them.  Where the fit is not
    :attr:`~relightviewer.probe.fisheye_circle.CircleFit.confident`, or its centre is not inside
    its half, the nominal circle of the half (centred, radius half the shorter side) is taken.

    Returns
    -------
    circles : ((cx, cy, r), (cx, cy, r))
    sources : (str, str)
        ``"detected"`` or ``"nominal"`` for each half.
    fits : (CircleFit or None, CircleFit or None)
        Only with ``with_fits``: the fits (in each half's coordinates) for a confidence report.
    """
    from relightviewer.probe.fisheye_circle import detect_circle_rays

    left, right, off = split_dual(frame)
    circles, sources, fits = [], [], []
    for half, nm, dx in ((left, "left half", 0), (right, "right half", off)):
        hh, ww = half.shape[:2]
        nominal = ((ww - 1) / 2.0, (hh - 1) / 2.0, min(hh, ww) / 2.0)
        try:
            fit = detect_circle_rays(half, threshold=threshold, name=f"{name} ({nm})")
        except InputError:
            fit = None
        ok = (
            fit is not None
            and fit.confident
            and 0 <= fit.cx < ww
            and 0 <= fit.cy < hh
            and 0.25 * min(hh, ww) < fit.radius < 0.75 * max(hh, ww)
        )
        c = (fit.cx, fit.cy, fit.radius) if ok else nominal
        circles.append((c[0] + dx, c[1], c[2]))
        sources.append("detected" if ok else "nominal")
        fits.append(fit)
    if with_fits:
        return (circles[0], circles[1]), (sources[0], sources[1]), (fits[0], fits[1])
    return (circles[0], circles[1]), (sources[0], sources[1])


# ----------------------------------------------------------------------------------------------
# Projection
# ----------------------------------------------------------------------------------------------


def fisheye_pixels(d: np.ndarray, lens: FisheyeLens) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where world directions ``(..., 3)`` land in a fisheye image.

    Returns ``(x, y, theta)``: pixel-index coordinates and the angle from the optical axis
    (radians); points with ``theta > lens.half_fov`` are outside the image circle.
    """
    d = np.asarray(d)
    if d.dtype not in (np.float32, np.float64):
        d = d.astype(np.float64)
    t = d.dtype.type
    rot = np.asarray(lens.rotation, dtype=np.float64)
    d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
    if np.array_equal(rot, np.eye(3)):
        lx, ly, lz = d0, d1, d2
    else:  # l = Rᵀ d, component by component (a (N, 3) @ (3, 3) matmul is slow under BLAS threading)
        lx, ly, lz = (t(rot[0, i]) * d0 + t(rot[1, i]) * d1 + t(rot[2, i]) * d2 for i in range(3))
    rho = np.hypot(lx, ly)
    theta = np.arctan2(rho, -lz)
    r = lens_radius(theta, lens.model, lens.fov, lens.radius).astype(d.dtype, copy=False)
    tiny = t(1e-12)
    s = r / np.maximum(rho, tiny)
    s[rho <= tiny] = 0.0
    return t(lens.cx) + s * lx, t(lens.cy) - s * ly, theta


def _remap_cv2(image: np.ndarray, x: np.ndarray, y: np.ndarray):
    """OpenCV's multi-threaded bilinear remap (exact for float32 maps) of an (H, W, 3) float32
    image, shape ``x.shape + (3,)``, or None if unavailable (see :func:`convert._cv2_remap`)."""
    if image.dtype != np.float32 or image.ndim != 3 or image.shape[2] != 3:
        return None
    out = _cv2_remap(image, x, y)
    return None if out is None else out.reshape(x.shape + (3,))


def _bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray, fast: bool = True) -> np.ndarray:
    """Bilinear look-up at pixel-index coordinates (clamped to the image)."""
    if fast and x.size > 4096:
        out = _remap_cv2(image, np.asarray(x, np.float32), np.asarray(y, np.float32))
        if out is not None:
            return out
    h, w = image.shape[:2]
    x = np.clip(x, 0.0, w - 1.0)
    y = np.clip(y, 0.0, h - 1.0)
    x0 = np.minimum(x.astype(np.int32), w - 2) if w > 1 else np.zeros(x.shape, np.int32)
    y0 = np.minimum(y.astype(np.int32), h - 2) if h > 1 else np.zeros(y.shape, np.int32)
    fx = (x - x0).astype(np.float32)[..., None]
    fy = (y - y0).astype(np.float32)[..., None]
    flat = image.reshape(-1, image.shape[-1])
    i = y0.astype(np.int64) * w + x0
    dx = 1 if w > 1 else 0
    dy = w if h > 1 else 0
    top = flat[i] * (1 - fx) + flat[i + dx] * fx
    bot = flat[i + dy] * (1 - fx) + flat[i + dy + dx] * fx
    return top * (1 - fy) + bot * fy


def render_fisheye(
    probe, layout: str, lens: FisheyeLens, width: int, height: int | None = None, supersample: int = 2
) -> np.ndarray:
    """Photograph a probe with a fisheye lens: ``(height, width, 3) float32``, 0 outside the circle.

    The inverse of stitching, for tests and previews.  Each pixel averages ``supersample²``
    bilinear probe look-ups (those outside the circle count as black, so the rim is
    anti-aliased as on a sensor).
    """
    height = width if height is None else height
    probe = _check_image(probe, layout)
    acc = np.zeros((height, width, 3), dtype=np.float64)
    cnt = np.zeros((height, width), dtype=np.float64)
    offs = (np.arange(supersample) + 0.5) / supersample - 0.5
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    for oy in offs:
        for ox in offs:
            dx, dy = xx + ox - lens.cx, -(yy + oy - lens.cy)
            r = np.hypot(dx, dy)
            inside = r <= lens.radius
            theta = lens_angle(r, lens.model, lens.fov, lens.radius)
            s = np.where(r > 1e-12, np.sin(theta) / np.maximum(r, 1e-12), 0.0)
            dl = np.stack([dx * s, dy * s, -np.cos(theta)], axis=-1)
            d = rotate_directions(dl, lens.rotation)
            vals = sample_probe(probe, layout, d[inside])
            acc[inside] += vals
            cnt[inside] += 1
    # a sensor pixel on the rim integrates light over the part of it inside the circle
    return (acc / (supersample * supersample)).astype(np.float32)


# ----------------------------------------------------------------------------------------------
# Stitching
# ----------------------------------------------------------------------------------------------


def _latlong_dirs(height: int, dtype=np.float32) -> np.ndarray:
    w = 2 * height
    theta = (np.pi * (np.arange(height) + 0.5) / height).astype(dtype)
    phi = (2.0 * np.pi * ((np.arange(w) + 0.5) / w - 0.5)).astype(dtype)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    d = np.empty((height, w, 3), dtype=dtype)
    d[..., 0] = st * np.sin(phi)[None, :]
    d[..., 1] = ct
    d[..., 2] = -st * np.cos(phi)[None, :]
    return d


def _ramp(theta: np.ndarray, centre: float, width: float) -> np.ndarray:
    """Smooth weight: 1 for θ ≤ centre − width/2, 0 for θ ≥ centre + width/2 (cubic smoothstep)."""
    t = np.clip((centre + width / 2.0 - theta) / max(width, 1e-9), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


#: The seam residual is measured only where the seam is within this elevation (degrees) of the
#: horizon: near the zenith and nadir ends of the seam a dual-fisheye camera sees its own body,
#: hand or tripod and the sun's flare, with parallax of centimetres, which on the Gear 360 frame
#: dominated the residual and pulled the refinement to its ±8° bound.
SEAM_MAX_ELEVATION = 50.0


def _band_points(front: FisheyeLens, back: FisheyeLens, band: float, n: int) -> np.ndarray:
    """Unit directions (K, 3) on a lat-long grid of height n inside the overlap band, within
    :data:`SEAM_MAX_ELEVATION` of the horizon."""
    d = _latlong_dirs(n, np.float64).reshape(-1, 3)
    d = d[np.abs(d[:, 1]) < math.sin(math.radians(SEAM_MAX_ELEVATION))]
    _, _, tf = fisheye_pixels(d, front)
    _, _, tb = fisheye_pixels(d, back)
    lim = math.pi / 2 + band / 2
    keep = (np.abs(tf - math.pi / 2) <= band / 2) & (tf < front.half_fov) & (tb < back.half_fov) & (tb < lim)
    return d[keep]


def _in_frame(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether pixel-index coordinates fall on the image (circles may run past the frame)."""
    h, w = image.shape[:2]
    return (x >= -0.5) & (x <= w - 0.5) & (y >= -0.5) & (y <= h - 0.5)


def _log_lum(v: np.ndarray) -> np.ndarray:
    return np.log(np.maximum(v.mean(axis=-1), 1e-6))


def _usable(vf: np.ndarray, vb: np.ndarray, clip: float | None) -> np.ndarray:
    ok = (vf.min(axis=-1) > 1e-5) & (vb.min(axis=-1) > 1e-5)
    if clip is not None:
        ok &= (vf.max(axis=-1) < clip) & (vb.max(axis=-1) < clip)
    return ok


def _residual(front_img, back_img, front, back, pts, clip, vf=None, outside: float | None = None):
    """Seam residual: mean |Δ log luminance| of the two lenses at ``pts`` (median difference
    removed).

    Samples the front lens cannot use (clipped, dark, outside its circle) are left out.  Back
    samples outside the back circle or clipped are left out too, unless ``outside`` is given:
    then they count with that difference, so that an optimiser cannot lower the residual by
    turning hard parts of the seam out of view.  Returns ``(residual, samples used)``.
    """
    xf, yf, tf = fisheye_pixels(pts, front)
    if vf is None:
        vf = _bilinear(front_img, xf, yf)
    xb, yb, tb = fisheye_pixels(pts, back)
    vb = _bilinear(back_img, xb, yb)
    ok_f = (vf.min(axis=-1) > 1e-5) & (tf < front.half_fov) & _in_frame(front_img, xf, yf)
    if clip is not None:
        ok_f &= vf.max(axis=-1) < clip
    ok_b = (vb.min(axis=-1) > 1e-5) & (tb < back.half_fov) & _in_frame(back_img, xb, yb)
    if clip is not None:
        ok_b &= vb.max(axis=-1) < clip
    both = ok_f & ok_b
    n = int(both.sum())
    if n < 16:
        return float("inf"), n
    diff = _log_lum(vf[both]) - _log_lum(vb[both])
    diff = np.abs(diff - np.median(diff))
    if outside is None:
        return float(np.mean(diff)), n
    n_f = int(ok_f.sum())
    return float((diff.sum() + outside * (n_f - n)) / max(n_f, 1)), n_f


def _blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of an (H, W, 3) float32 image (OpenCV when present, else scipy)."""
    if sigma <= 0.3:
        return image
    try:
        import cv2

        return cv2.GaussianBlur(image, (0, 0), sigmaX=sigma, sigmaY=sigma, borderType=cv2.BORDER_REPLICATE)
    except ImportError:  # pragma: no cover
        from scipy.ndimage import gaussian_filter

        return gaussian_filter(image, (sigma, sigma, 0), mode="nearest")


def _refine_rotation(front_img, back_img, front, back, band, clip, progress, max_angle=8.0, fov=False, max_dfov=10.0):
    """Minimise the overlap-band difference over the back lens's (yaw, pitch, roll) and, with
    ``fov``, a common change of both lenses' field of view (±``max_dfov``, 10°).

    Nelder–Mead on the mean absolute log-luminance difference (robust to parallax), coarse to
    fine: the images are blurred (σ = 6, 2, 0.8 px at a 640 px radius) and the band sampled more
    densely at each stage, which widens the basin of convergence to a few degrees.
    Returns ``(yaw, pitch, roll, dfov)``.
    """
    from scipy.optimize import minimize

    k_par = 4 if fov else 3
    total = np.zeros(k_par)
    stages = ((6.0, 96, 2.0), (2.0, 192, 0.7), (0.8, 384, 0.25))
    scale = max(front.radius, back.radius) / 640.0

    def lenses(q):
        if not fov:
            return front, back.rotated(*q[:3])
        return replace(front, fov=front.fov + q[3]), replace(back, fov=back.fov + q[3]).rotated(*q[:3])

    for k, (sigma, n, step) in enumerate(stages):
        s = sigma * scale
        fi = _blur(front_img, s)
        bi = _blur(back_img, s)
        f0, b0 = lenses(total)
        pts = _band_points(f0, b0, band, n)
        if pts.shape[0] < 32:
            break

        base = total.copy()

        def cost(p, fi=fi, bi=bi, pts=pts, base=base):
            q = base + p
            if np.abs(q[:3]).max() > max_angle or (fov and abs(q[3]) > max_dfov):
                return 1e3 + float(np.abs(q).max())
            f1, b1 = lenses(q)
            return _residual(fi, bi, f1, b1, pts, clip, outside=1.0)[0]

        res = minimize(
            cost,
            np.zeros(k_par),
            method="Nelder-Mead",
            options={
                "initial_simplex": np.vstack([np.zeros(k_par), np.eye(k_par) * step]),
                "xatol": 0.005,
                "fatol": 1e-7,
            },
        )
        if res.fun < cost(np.zeros(k_par)):
            total = total + res.x
        report(progress, 0.1 + 0.5 * (k + 1) / len(stages), "refining back-lens rotation")
    out = [float(v) for v in total]
    return (out + [0.0])[:4]


def stitch_fisheyes(
    front_image,
    back_image,
    front: FisheyeLens | None = None,
    back: FisheyeLens | None = None,
    height: int | None = None,
    *,
    fov: float = 194.0,
    model: str = "equidistant",
    band: float | None = None,
    refine: bool = True,
    refine_fov: bool = False,
    equalise: bool = True,
    clip: float | None = None,
    rim_margin: float = 2.0,
    progress: ProgressFn | None = None,
) -> tuple[np.ndarray, StitchReport]:
    """Stitch two opposite fisheye images into one lat-long probe.

    Parameters
    ----------
    front_image, back_image : (H, W, 3) float arrays
        Linear radiance (merge HDR exposures per lens first: :func:`merge_fisheye_exposures` in
        :mod:`relightviewer.probe.fisheye_hdr`), or LDR values in [0, 1] for a preview.
    front, back : FisheyeLens, optional
        Lens geometry; circles are detected when not given (``fov`` and ``model`` apply).  A
        given ``back`` keeps its rotation as the starting point (default :data:`BACK_BASE`).
    height : int, optional
        Output lat-long height (width 2H).  Default: the fisheye's resolution on the horizon.
    band : float, optional
        Full width of the feathered blend band in degrees, centred on the 90° seam.  Default:
        80 % of the usable overlap (2 × (fov/2 − rim margin − 90°)), at most 20°.
    refine : bool
        Refine the back lens's rotation (yaw, pitch, roll, within ±8°) by minimising the mean
        absolute log-luminance difference in the band, coarse to fine.
    refine_fov : bool
        Also refine a common change of both lenses' field of view (±10°) with the rotation, for
        lenses whose nominal field of view is not trusted.
    equalise : bool
        Equalise per-channel colour between the lenses (auto white balance differences): gains
        from the median log ratio in the band, split evenly so the overall level is kept.
    clip : float, optional
        Values at or above this are treated as clipped and ignored when comparing the lenses
        (e.g. 0.98 for LDR input).
    rim_margin : float
        Degrees inside each circle's rim that are not used (the vignetted, ringed edge of real
        lenses; at most a quarter of ``fov − 180°``); the default band and the blend weights
        stop there.  Pixels that fall outside
        the frame (a circle running past the sensor) get no weight either.
    progress : callable, optional

    Returns
    -------
    latlong : (height, 2 height, 3) float32
    report : StitchReport
    """
    fi = _as_rgb(front_image, "front")
    bi = _as_rgb(back_image, "back")
    report(progress, 0.0, "finding image circles")
    sources = ["given", "given"]
    if front is None:
        front = FisheyeLens(*_find_circle(fi, "front image"), fov, model)
        sources[0] = "detected"
    if back is None:
        back = FisheyeLens(*_find_circle(bi, "back image"), fov, model, BACK_BASE)
        sources[1] = "detected"
    for lens, nm in ((front, "front"), (back, "back")):
        if lens.fov < 180.0:
            raise InputError(
                f"{nm} lens: a {lens.fov:g}° field of view cannot cover a hemisphere; two lenses need ≥ 180°"
            )
    if not rim_margin >= 0.0:
        raise InputError(f"rim margin must be ≥ 0 degrees, not {rim_margin:g}")
    # at most half of each lens's reach past 90°, so that some overlap always remains
    margin = math.radians(min(rim_margin, max(min(front.fov, back.fov) - 180.0, 0.0) / 4.0))
    overlap = 2.0 * (min(front.half_fov, back.half_fov) - margin - math.pi / 2)
    band_rad = min(0.8 * overlap, math.radians(20.0)) if band is None else math.radians(band)
    if band_rad < 0 or band_rad > max(overlap, 0.0) + 1e-9:
        raise OptionError(
            f"blend band {math.degrees(band_rad):.1f}° is wider than the lenses' overlap "
            f"({math.degrees(overlap):.1f}°); give a smaller {{blend}}", blend="band"
        )
    if height is None:
        if front.model == "equidistant":
            px_per_rad = front.radius / front.half_fov
        else:  # dr/dθ at the horizon
            px_per_rad = front.radius * math.cos(math.pi / 4) / (2.0 * math.sin(front.half_fov / 2.0))
        height = max(8, int(round(math.pi * px_per_rad / 2.0)) * 2)

    rep = StitchReport(front, back, band_deg=math.degrees(band_rad), circle_sources=tuple(sources))
    pts = _band_points(front, back, band_rad, 256) if band_rad > 0 else np.zeros((0, 3))
    if pts.shape[0] >= 16:
        rep.residual_before, rep.overlap_samples = _residual(fi, bi, front, back, pts, clip)
    if refine and pts.shape[0] >= 32:
        *corr, dfov = _refine_rotation(fi, bi, front, back, band_rad, clip, progress, fov=refine_fov)
        if refine_fov:
            front = replace(front, fov=front.fov + dfov)
            back = replace(back, fov=back.fov + dfov)
        back = back.rotated(*corr)
        rep.correction = tuple(corr)
        rep.front, rep.back = front, back
        pts = _band_points(front, back, band_rad, 256)
    if pts.shape[0] >= 16:
        rep.residual_after, rep.overlap_samples = _residual(fi, bi, front, back, pts, clip)
    gf = gb = np.ones(3, dtype=np.float32)
    if equalise and pts.shape[0] >= 16:
        vf = _bilinear(fi, *fisheye_pixels(pts, front)[:2])
        vb = _bilinear(bi, *fisheye_pixels(pts, back)[:2])
        ok = _usable(vf, vb, clip)
        if ok.sum() >= 16:
            m = np.median(np.log(vf[ok]) - np.log(vb[ok]), axis=0)
            gf = np.exp(-m / 2).astype(np.float32)
            gb = np.exp(m / 2).astype(np.float32)
    rep.gains_front = tuple(float(g) for g in gf)
    rep.gains_back = tuple(float(g) for g in gb)

    report(progress, 0.65, "mapping lenses into the lat-long")
    d = _latlong_dirs(height)
    out = np.zeros((height, 2 * height, 3), dtype=np.float32)
    wsum = np.zeros((height, 2 * height), dtype=np.float32)
    mapped = []
    for lens, img, g in ((front, fi, gf), (back, bi, gb)):
        x, y, th = fisheye_pixels(d, lens)
        w = _ramp(th, math.pi / 2, band_rad) if band_rad > 0 else (th <= math.pi / 2).astype(np.float32)
        w = np.where((th <= lens.half_fov - margin) & _in_frame(img, x, y), w, np.float32(0.0)).astype(np.float32)
        vals = _bilinear(img, x, y)
        vals *= (w[..., None] * g).astype(np.float32)
        out += vals
        wsum += w
        mapped.append((lens, img, g, x, y, th))
        report(progress, 0.65 + 0.35 * (1 if lens is back else 0.5), "mapping lenses into the lat-long")
    np.divide(out, wsum[..., None], out=out, where=wsum[..., None] > 0)
    # Directions neither weighted lens covers (a refined rotation can turn the back lens's usable
    # circle off one side of the seam; a circle cut by the frame): take whatever lens sees them,
    # the rim margin included, weighted by how far inside its circle they are.
    hole = wsum <= 0
    if hole.any():
        acc = np.zeros((int(hole.sum()), 3), np.float32)
        wacc = np.zeros(acc.shape[0], np.float32)
        for lens, img, g, x, y, th in mapped:
            xs, ys, ts = x[hole], y[hole], th[hole]
            wt = np.where(_in_frame(img, xs, ys), np.maximum(lens.half_fov - ts, 0.0), 0.0).astype(np.float32)
            acc += _bilinear(img, xs, ys) * (wt[:, None] * g).astype(np.float32)
            wacc += wt
        filled = np.zeros_like(acc)
        np.divide(acc, wacc[:, None], out=filled, where=wacc[:, None] > 0)
        # still nothing: just past the frame edge of both lenses; extend the nearer frame's edge
        rest = np.flatnonzero(wacc <= 0)
        if rest.size:
            best = np.full(rest.size, np.inf, np.float32)
            for lens, img, g, x, y, th in mapped:
                xs, ys, ts = x[hole][rest], y[hole][rest], th[hole][rest]
                hh, ww = img.shape[:2]
                gap = np.maximum(np.maximum(-0.5 - xs, xs - (ww - 0.5)), np.maximum(-0.5 - ys, ys - (hh - 0.5)))
                gap = np.where(ts < lens.half_fov, np.maximum(gap, 0.0), np.inf).astype(np.float32)
                take = gap < best
                if take.any():
                    filled[rest[take]] = _bilinear(img, xs[take], ys[take], fast=False) * g
                    best[take] = gap[take]
        out[hole] = filled
        rep.filled_fraction = float(np.count_nonzero(filled.max(axis=-1) > 0)) / hole.size
    return out, rep


def _as_rgb(image, name: str) -> np.ndarray:
    a = np.asarray(image)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=-1)
    if a.ndim != 3 or a.shape[-1] not in (3, 4):
        raise ShapeMismatchError(f"{name} fisheye image must be (H, W, 3), not {a.shape}")
    a = a[..., :3].astype(np.float32, copy=False)
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} fisheye image contains NaN or infinite pixels")
    return np.ascontiguousarray(a)


def stitch_dual_fisheye(
    frame,
    height: int | None = None,
    *,
    fov: float = 194.0,
    model: str = "equidistant",
    circles=None,
    **kwargs,
) -> tuple[np.ndarray, StitchReport]:
    """Stitch a dual-fisheye frame (FRONT circle on the left, BACK on the right, as 360 cameras
    write them).  ``circles`` = ``((cx, cy, r), (cx, cy, r))`` in frame coordinates, detected when
    None.  Other keywords as :func:`stitch_fisheyes`; the reported circles are in each half's
    coordinates (the right one shifted left by half the frame width)."""
    a = _as_rgb(frame, "dual-fisheye")
    left, right, off = split_dual(a)
    if circles is None:
        (c1, c2), sources = detect_dual_circles(a)
    else:
        (c1, c2), sources = circles, ("given", "given")
    front = FisheyeLens(c1[0], c1[1], c1[2], fov, model)
    back = FisheyeLens(c2[0] - off, c2[1], c2[2], fov, model, BACK_BASE)
    out, rep = stitch_fisheyes(left, right, front, back, height, **kwargs)
    rep.circle_sources = sources
    return out, rep
