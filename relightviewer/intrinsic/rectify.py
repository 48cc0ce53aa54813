"""Perspective correction: map a wall quadrilateral in a photo to a fronto-parallel texture.

A four-point homography sends the photo's wall corners to the corners of a ``width × height``
texture.  Each texture pixel is the mean of ``n × n`` bilinear samples spread over its area,
pulled back through the homography; ``n`` is chosen per block of rows from the local footprint
(the largest singular value of the map's Jacobian), so minified parts of the wall are area
filtered (no aliasing of siding or brick) and magnified parts are plainly bilinear.

Conventions
-----------
* Pixel coordinates are continuous with the origin at the *top-left corner* of the top-left
  pixel: x to the right, y down, the centre of pixel ``(row i, column j)`` at ``(j + 0.5, i + 0.5)``
  — the coordinates an image viewer shows under the mouse.
* Corners are given in the order **top-left, top-right, bottom-right, bottom-left** of the
  wall (clockwise as seen in the photo); they map to texture points ``(0, 0)``, ``(W, 0)``,
  ``(W, H)``, ``(0, H)``.

References
----------
.. [1] R. Hartley, A. Zisserman, *Multiple View Geometry in Computer Vision*, 2nd ed., 2004,
   §4.1 (DLT) and §4.4.4 (normalisation).
.. [2] P. Heckbert, "Fundamentals of texture mapping and image warping", MS thesis, UC Berkeley,
   1989 (footprints and supersampling when minifying).
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import InputError, OptionError
from relightviewer.progress import ProgressFn, report

__all__ = [
    "CORNER_ORDER",
    "homography",
    "apply_homography",
    "rectify",
    "parse_corners",
    "parse_size",
    "default_size",
    "footprint",
]

CORNER_ORDER = ("top-left", "top-right", "bottom-right", "bottom-left")


def _normalise_points(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = p.mean(axis=0)
    d = np.sqrt(((p - c) ** 2).sum(axis=1)).mean()
    s = np.sqrt(2.0) / d if d > 0 else 1.0
    t = np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])
    return (p - c) * s, t


def homography(src, dst) -> np.ndarray:
    """The 3×3 homography ``H`` with ``dst ~ H · src`` for four point pairs (normalised DLT).

    Parameters
    ----------
    src, dst : (4, 2) arrays of (x, y)

    Returns
    -------
    (3, 3) float64, scaled so that ``H[2, 2] == 1`` where possible

    Raises
    ------
    InputError
        Three of the points are collinear (no unique homography).
    """
    src = np.asarray(src, np.float64).reshape(-1, 2)
    dst = np.asarray(dst, np.float64).reshape(-1, 2)
    if src.shape != (4, 2) or dst.shape != (4, 2):
        raise InputError(f"a homography needs exactly 4 point pairs, got {len(src)} and {len(dst)}")
    for pts, name in ((src, "source"), (dst, "target")):
        for i in range(4):
            a, b, c = (pts[j] for j in range(4) if j != i)
            area = abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
            scale = max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1]), 1e-300) ** 2
            if area <= 1e-9 * scale:
                raise InputError(
                    f"three of the four {name} corners are collinear (or coincide): {pts.tolist()}; "
                    f"give the corners of a real quadrilateral in the order {', '.join(CORNER_ORDER)}"
                )
    ps, ts = _normalise_points(src)
    pd, td = _normalise_points(dst)
    a = np.zeros((8, 9))
    for i, ((x, y), (u, v)) in enumerate(zip(ps, pd)):
        a[2 * i] = [-x, -y, -1, 0, 0, 0, u * x, u * y, u]
        a[2 * i + 1] = [0, 0, 0, -x, -y, -1, v * x, v * y, v]
    _, _, vt = np.linalg.svd(a)
    hn = vt[-1].reshape(3, 3)
    h = np.linalg.inv(td) @ hn @ ts
    if abs(h[2, 2]) > 1e-12:
        h = h / h[2, 2]
    return h


def apply_homography(h: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Map points ``(x, y)`` (arrays of any one shape) through ``h``; returns ``(x', y')``."""
    w = h[2, 0] * x + h[2, 1] * y + h[2, 2]
    return (h[0, 0] * x + h[0, 1] * y + h[0, 2]) / w, (h[1, 0] * x + h[1, 1] * y + h[1, 2]) / w


def footprint(h_inv: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Largest singular value of the Jacobian of ``(u, v) ↦ h_inv(u, v)`` (source pixels per texel)."""
    w = h_inv[2, 0] * u + h_inv[2, 1] * v + h_inv[2, 2]
    x = (h_inv[0, 0] * u + h_inv[0, 1] * v + h_inv[0, 2]) / w
    y = (h_inv[1, 0] * u + h_inv[1, 1] * v + h_inv[1, 2]) / w
    j11 = (h_inv[0, 0] - x * h_inv[2, 0]) / w
    j12 = (h_inv[0, 1] - x * h_inv[2, 1]) / w
    j21 = (h_inv[1, 0] - y * h_inv[2, 0]) / w
    j22 = (h_inv[1, 1] - y * h_inv[2, 1]) / w
    # Largest singular value of [[j11, j12], [j21, j22]] in closed form.
    a = j11 * j11 + j12 * j12 + j21 * j21 + j22 * j22
    det = j11 * j22 - j12 * j21
    return np.sqrt(0.5 * (a + np.sqrt(np.maximum(a * a - 4.0 * det * det, 0.0))))


def _bilinear_accumulate(image, x, y, acc, weight):
    """Add bilinear samples of ``image`` at (x, y) (continuous coords) into ``acc``; count into ``weight``.

    Samples inside the image rectangle ``[0, W] × [0, H]`` count; within half a pixel of the
    border the edge pixels are extended (``mode="nearest"``).
    """
    from scipy.ndimage import map_coordinates

    h, w = image.shape[:2]
    inside = (x >= 0.0) & (x <= w) & (y >= 0.0) & (y <= h)
    coords = np.stack([y - 0.5, x - 0.5])
    for ch in range(image.shape[2]):
        val = map_coordinates(image[..., ch], coords, order=1, mode="nearest", prefilter=False)
        acc[..., ch] += np.where(inside, val, 0.0)
    weight += inside


def rectify(
    image: np.ndarray,
    corners,
    size: tuple[int, int],
    *,
    samples: int | None = None,
    max_samples: int = 16,
    fill: float = 0.0,
    progress: ProgressFn | None = None,
    return_coverage: bool = False,
):
    """Warp the wall quadrilateral ``corners`` of ``image`` to a ``size = (width, height)`` texture.

    Parameters
    ----------
    image : (H, W, C) or (H, W) array
    corners : (4, 2) array-like or 8 numbers
        ``x, y`` of the wall's top-left, top-right, bottom-right, bottom-left corners in the
        photo (see the module's conventions).
    size : (width, height)
        Texture size in pixels.
    samples : int, optional
        Samples per axis per texel; default adaptive: ``ceil(footprint)`` per block of rows,
        clipped to ``[1, max_samples]``.
    max_samples : int
        Upper limit of the adaptive rate.
    fill : float
        Value of texels whose area lies wholly outside the photo.
    progress : callable, optional
    return_coverage : bool
        Also return the fraction of each texel's samples that fell inside the photo.

    Returns
    -------
    texture : (height, width, C) float32 (or (height, width) for a 2-D input)
    coverage : (height, width) float32, only with ``return_coverage``

    Examples
    --------
    >>> import numpy as np
    >>> img = np.arange(12.0).reshape(3, 4)
    >>> out = rectify(img, [0, 0, 4, 0, 4, 3, 0, 3], (4, 3))   # the identity map
    >>> bool(np.allclose(out, img))
    True
    """
    img = np.asarray(image)
    squeeze = img.ndim == 2
    if squeeze:
        img = img[..., None]
    if img.ndim != 3 or img.shape[0] < 1 or img.shape[1] < 1:
        raise InputError(f"rectify needs an (H, W) or (H, W, C) image, got shape {np.shape(image)}")
    pts = np.asarray(corners, np.float64).reshape(-1, 2)
    if pts.shape != (4, 2) or not np.all(np.isfinite(pts)):
        raise InputError(f"rectify needs 4 finite corners (8 numbers), got {np.asarray(corners).tolist()}")
    tw, th = (int(size[0]), int(size[1]))
    if tw < 1 or th < 1:
        raise InputError(f"the texture size must be at least 1x1, got {tw}x{th}")
    dst = np.array([[0.0, 0.0], [tw, 0.0], [tw, th], [0.0, th]])
    h_inv = homography(dst, pts)  # texture -> photo
    # The quadrilateral must be convex and keep its orientation, or the map folds over.
    wq = h_inv[2, 0] * dst[:, 0] + h_inv[2, 1] * dst[:, 1] + h_inv[2, 2]
    if not (np.all(wq > 0) or np.all(wq < 0)):
        raise InputError(
            f"the corners {pts.tolist()} do not form a convex quadrilateral in the order {', '.join(CORNER_ORDER)}"
        )
    src = img.astype(np.float32, copy=False)
    out = np.empty((th, tw, img.shape[2]), np.float32)
    cov = np.empty((th, tw), np.float32)
    block = max(1, min(th, (1 << 18) // max(tw, 1)))
    u = np.arange(tw, dtype=np.float64)[None, :]
    for r0 in range(0, th, block):
        r1 = min(th, r0 + block)
        v = np.arange(r0, r1, dtype=np.float64)[:, None]
        if samples is None:
            uu = np.concatenate([u, u + 1.0], axis=1)
            fp = footprint(h_inv, np.broadcast_to(uu, (2, uu.shape[1])), np.array([[r0], [r1]], np.float64))
            n = int(np.clip(np.ceil(fp.max() - 1e-9), 1, max_samples))
        else:
            n = int(samples)
            if n < 1:
                raise InputError(f"samples must be at least 1, got {samples}")
        acc = np.zeros((r1 - r0, tw, img.shape[2]), np.float64)
        cnt = np.zeros((r1 - r0, tw), np.float64)
        offs = (np.arange(n) + 0.5) / n
        for oy in offs:
            for ox in offs:
                x, y = apply_homography(h_inv, u + ox, v + oy)
                _bilinear_accumulate(src, x, y, acc, cnt)
        good = cnt > 0
        out[r0:r1] = np.where(good[..., None], acc / np.maximum(cnt, 1.0)[..., None], fill)
        cov[r0:r1] = cnt / float(n * n)
        report(progress, r1 / th, "rectifying")
    result = out[..., 0] if squeeze else out
    return (result, cov) if return_coverage else result


def parse_corners(text: str) -> np.ndarray:
    """``"X1,Y1,X2,Y2,X3,Y3,X4,Y4"`` → ``(4, 2)`` float64 (top-left, top-right, bottom-right, bottom-left).

    Raises :class:`~relightviewer.errors.OptionError` about option ``corners`` (a front end names
    it: ``--rectify`` on the command line, the dialog's field in the GUI).
    """
    parts = [p for p in text.replace(";", ",").replace(" ", ",").split(",") if p]
    try:
        vals = [float(p) for p in parts]
    except ValueError as exc:
        raise OptionError(f"{{corners}} {text!r}: corners must be 8 numbers X1,Y1,...,X4,Y4",
                          corners="rectify corners") from exc
    if len(vals) != 8 or not all(np.isfinite(vals)):
        raise OptionError(
            f"{{corners}} {text!r}: expected 8 finite numbers X1,Y1,X2,Y2,X3,Y3,X4,Y4 "
            f"({', '.join(CORNER_ORDER)}), got {len(vals)}",
            corners="rectify corners",
        )
    return np.asarray(vals, np.float64).reshape(4, 2)


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` → ``(W, H)`` (positive integers); errors are about option ``size``."""
    t = text.lower().replace("×", "x")
    parts = t.split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError as exc:
        raise OptionError(f"{{size}} {text!r}: expected WIDTHxHEIGHT, e.g. 1024x768", size="texture size") from exc
    if w < 1 or h < 1 or w * h > 1 << 28:
        raise OptionError(f"{{size}} {text!r}: width and height must be positive (and at most 2^28 pixels)",
                          size="texture size")
    return w, h


def default_size(corners) -> tuple[int, int]:
    """A texture size that keeps the quadrilateral's mean edge lengths (no up- or down-sampling on average)."""
    p = np.asarray(corners, np.float64).reshape(4, 2)
    top = np.linalg.norm(p[1] - p[0])
    bottom = np.linalg.norm(p[2] - p[3])
    left = np.linalg.norm(p[3] - p[0])
    right = np.linalg.norm(p[2] - p[1])
    return max(1, int(round(0.5 * (top + bottom)))), max(1, int(round(0.5 * (left + right))))
