"""Convert light probes between layouts, at any size, with an optional rotation.

Layouts (conventions of shared/DESIGN.md and :mod:`relightviewer.probe.layouts`):

===============  ===================  ===============================================
name             array                 size means
===============  ===================  ===============================================
``latlong``      ``(H, 2H, 3)``        H (the height)
``angular``      ``(N, N, 3)``         N (Debevec's angular map, −Z at the centre)
``mirrorball``   ``(N, N, 3)``         N (orthographic ball seen from +Z)
``cube``         ``(6, N, N, 3)``      N; GL face order, uploads to ``texture_cube`` unchanged
``faces``        ``(6, N, N, 3)``      the same array, stored as six files by :mod:`.io`
``cross-h``      ``(3N, 4N, 3)``       N (face size)
``cross-v``      ``(4N, 3N, 3)``       N (HDR Shop vertical cross)
``strip``        ``(6N, N, 3)``        N (OpenEXR cube envmap)
===============  ===================  ===============================================

Cube-family conversions (cube ↔ faces ↔ crosses ↔ strip at the same face size, no rotation)
are lossless permutations of texels.  Everything else is resampled by gathering: every output
pixel is the solid-angle-weighted mean of ``s × s`` stratified sub-samples over its footprint,
each a bilinear look-up into the source.  Bilinear look-ups wrap across lat-long seams and the
poles and across cube face edges (faces are padded with their neighbours' texels), so there are
no seams.  When the source is much finer than the output it is first reduced by exact 2 × 2
area filters (solid-angle weighted box, which conserves Σ L Ω exactly) while it stays at least
twice as fine; the sub-samples (``s = ⌈2 × ratio⌉``, 2–8) cover the rest.  Clear upsampling
(output pixels under 0.7 × the source's) is plain bilinear.

Peaks — pixels brighter than 16 × the probe's mean radiance, a sun or a lamp — would alias in
any filter of a few taps, so their excess over that level is moved out of the gather and
splatted conservatively: each peak pixel is cut into sub-pixels whose exact share of
``excess × Ω`` lands in the output pixel containing them.  Output pixels next to the peaks
(where the clipped plateau left in the gathered part sits) are re-gathered with 4× denser
sub-samples.  Together, power (Σ radiance × solid angle) is preserved to < 0.3 % for outputs of
8 pixels a side or more, to 0.02 % on rooitou_park (sun 64,890) at usual sizes, in either
direction (benchmarks/probe.md); tiny outputs (2–6 px disks) can be off by up to ~1 %.

References
----------
P. Debevec, "Rendering synthetic objects into real scenes", SIGGRAPH 1998 (angular map).
OpenEXR, ``ImfEnvmap.h`` (lat-long and cube envmap conventions).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.probe import layouts as L
from relightviewer.probe.rotation import rotate_directions, rotation_matrix
from relightviewer.progress import ProgressFn, report
from relightviewer.validate import PROBE_LAYOUTS, check_cube, check_layout, check_probe, probe_size

__all__ = [
    "LAYOUTS",
    "CUBE_FAMILY",
    "convert_probe",
    "convert_probe_bands",
    "to_latlong",
    "to_cube",
    "cube_from_layout",
    "cube_to_layout",
    "layout_size",
    "layout_shape",
    "solid_angles",
    "probe_power",
    "sample_probe",
    "rotate_probe",
]

#: Every layout name :func:`convert_probe` accepts.
LAYOUTS = PROBE_LAYOUTS
#: Layouts that hold the six faces of a cube map.
CUBE_FAMILY = ("cube", "faces", "cross-h", "cross-v", "strip")

_EPS = 1e-9


def _check_image(image, layout: str, finite: str = "raise") -> np.ndarray:
    """``image`` checked as a probe of ``layout`` (:func:`relightviewer.validate.check_probe`).

    Kept for :mod:`relightviewer.probe.fisheye`; new code calls ``check_probe`` directly.
    """
    return check_probe(image, layout, "probe image", finite=finite)


def layout_shape(layout: str, size: int) -> tuple[int, ...]:
    """Array shape of a probe of ``layout`` with ``size`` (see the module table)."""
    check_layout(layout)
    n = int(size)
    if n < 1:
        raise InputError(f"probe size must be a positive integer, not {size}")
    if layout == "latlong":
        return (n, 2 * n, 3)
    if layout in L.DISK_LAYOUTS:
        return (n, n, 3)
    if layout in ("cube", "faces"):
        return (6, n, n, 3)
    (rows, cols), _ = L.CUBE_FILE_LAYOUTS[layout]
    return (rows * n, cols * n, 3)


def layout_size(image, layout: str) -> int:
    """The ``size`` of a probe array (lat-long height, face size, disk side); checks the shape.

    The rule is :func:`relightviewer.validate.probe_size` (ShapeMismatchError, InputError).
    """
    return probe_size(np.shape(image), layout)


# ----------------------------------------------------------------------------------------------
# Lossless cube-family rearrangements
# ----------------------------------------------------------------------------------------------


def cube_from_layout(image, layout: str) -> np.ndarray:
    """The ``(6, N, N, 3)`` GL cube of a cube-family probe (exact texel permutation)."""
    _cube_layout(layout)
    return _cube_from_layout(check_probe(image, layout), layout)


def cube_to_layout(cube, layout: str) -> np.ndarray:
    """Lay a ``(6, N, N, 3)`` GL cube out as ``layout`` (unused cross tiles are 0)."""
    _cube_layout(layout)
    return _cube_to_layout(check_cube(cube), layout)


def _cube_layout(layout: str) -> None:
    check_layout(layout)
    if layout not in CUBE_FAMILY:
        raise InputError(f"{layout} is not a cube layout; use convert_probe to resample it")


def _cube_from_layout(a: np.ndarray, layout: str) -> np.ndarray:
    """:func:`cube_from_layout` of a checked float32 probe (no validation)."""
    n = probe_size(a.shape, layout)
    if layout in ("cube", "faces"):
        return a
    _, tiles = L.CUBE_FILE_LAYOUTS[layout]
    cube = cube_buffer(n, zeros=True)
    for tr, tc, f, r, u in tiles:
        face, rows, cols = L.tile_index_maps(f, r, u, n)
        cube[face][rows, cols] = a[tr * n : (tr + 1) * n, tc * n : (tc + 1) * n]
    return cube


def cube_buffer(n: int, zeros: bool = False) -> np.ndarray:
    """An empty ``(6, N, N, 3) float32`` cube at the front of a buffer with room for its padded
    copy (``6 (N+2)² × 3``; the room is never touched, so costs no memory until used): a
    conversion that may overwrite its input pads such a cube in place instead of copying it
    (:class:`_CubeSource`; 1.2 GB for 4096² faces)."""
    n = int(n)
    buf = (np.zeros if zeros else np.empty)(6 * (n + 2) * (n + 2) * 3, np.float32)
    return buf[: 6 * n * n * 3].reshape(6, n, n, 3)


def _padded_room(cube: np.ndarray) -> np.ndarray | None:
    """The flat buffer of a :func:`cube_buffer` cube, ``6 (N+2)² × 3`` long (None for any other
    array)."""
    n = cube.shape[1]
    need = 6 * (n + 2) * (n + 2) * 3
    root = cube
    while isinstance(root.base, np.ndarray):
        root = root.base
    if not (cube.flags.c_contiguous and root.flags.c_contiguous and root.flags.writeable and root.dtype == np.float32
            and root.size >= need and cube.ctypes.data == root.ctypes.data):  # fmt: skip
        return None
    return root.reshape(-1)[:need]


def _cube_to_layout(c: np.ndarray, layout: str) -> np.ndarray:
    """:func:`cube_to_layout` of a checked float32 cube (no validation)."""
    n = c.shape[1]
    if layout in ("cube", "faces"):
        return c
    (rows_t, cols_t), tiles = L.CUBE_FILE_LAYOUTS[layout]
    out = np.zeros((rows_t * n, cols_t * n, 3), dtype=np.float32)
    for tr, tc, f, r, u in tiles:
        face, rows, cols = L.tile_index_maps(f, r, u, n)
        out[tr * n : (tr + 1) * n, tc * n : (tc + 1) * n] = c[face][rows, cols]
    return out


# ----------------------------------------------------------------------------------------------
# Solid angles and power
# ----------------------------------------------------------------------------------------------


def solid_angles(layout: str, size: int) -> np.ndarray:
    """Solid angle (sr) of every pixel of a ``layout`` probe of ``size``; sums to 4π.

    Shape ``layout_shape(layout, size)[:-1]``; pixels outside the disk or in the empty tiles of a
    cross have 0.
    """
    check_layout(layout)
    return _solid_angles_cached(layout, int(size)).copy()


@functools.lru_cache(maxsize=16)
def _solid_angles_cached(layout: str, size: int) -> np.ndarray:
    out = _solid_angles(layout, size)
    out.setflags(write=False)
    return out


def _solid_angles(layout: str, size: int) -> np.ndarray:
    if layout == "latlong":
        return L.latlong_solid_angles(size)
    if layout in L.DISK_LAYOUTS:
        return L.disk_solid_angles(layout, size)
    cube = L.cube_solid_angles(size)
    if layout in ("cube", "faces"):
        return cube
    return _cube_to_layout(np.repeat(cube[..., None], 3, axis=-1).astype(np.float32), layout)[..., 0].astype(np.float64)


def probe_power(image, layout: str) -> np.ndarray:
    """Total power ``Σ L Ω`` per channel, ``(3,) float64`` (W/m²·(radiance unit) × sr)."""
    a = check_probe(image, layout)
    n = probe_size(a.shape, layout)
    if layout in L.CUBE_FILE_LAYOUTS:
        a = _cube_from_layout(a, layout)
        layout = "cube"
    w = _solid_angles_cached(layout, n)
    return (a.astype(np.float64) * w[..., None]).reshape(-1, 3).sum(axis=0)


# ----------------------------------------------------------------------------------------------
# Sources: bilinear look-up by direction, exact 2x area reduction
# ----------------------------------------------------------------------------------------------


def _gather_bilinear(flat: np.ndarray, width: int, x: np.ndarray, y: np.ndarray, base=None, mask=None):
    """Bilinear look-up in a padded image flattened to ``(rows*width, 3)``.

    ``x, y`` are continuous coordinates in padded pixel units whose integer part addresses the
    top-left tap.  ``base`` is an optional per-point row offset (cube faces).
    """
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0).astype(np.float32)[..., None]
    fy = (y - y0).astype(np.float32)[..., None]
    i = y0.astype(np.int64) * width + x0.astype(np.int64)
    if base is not None:
        i += base
    v00, v01, v10, v11 = flat[i], flat[i + 1], flat[i + width], flat[i + width + 1]
    if mask is None:
        top = v00 + (v01 - v00) * fx
        bot = v10 + (v11 - v10) * fx
        return top + (bot - top) * fy
    m = mask
    w00 = (1 - fx) * (1 - fy) * m[i][..., None]
    w01 = fx * (1 - fy) * m[i + 1][..., None]
    w10 = (1 - fx) * fy * m[i + width][..., None]
    w11 = fx * fy * m[i + width + 1][..., None]
    ws = w00 + w01 + w10 + w11
    out = v00 * w00 + v01 * w01 + v10 * w10 + v11 * w11
    return np.where(ws > 0, out / np.maximum(ws, 1e-30), 0.0).astype(np.float32)


#: Look-ups per call from which OpenCV's ``remap`` serves them (the numpy gather below).
_FAST_POINTS = 4096


def _use_cv2(count: int, fast: bool | None) -> bool:
    """Whether a call of ``count`` look-ups goes to OpenCV: ``fast`` when given (a conversion
    decides per output pixel, so that a pixel's value does not depend on how it is batched),
    else whether the call is large (OpenCV's bilinear weights are 1/32 pixel, numpy's exact)."""
    return count >= _FAST_POINTS if fast is None else bool(fast)


def _remap(pad: np.ndarray, x: np.ndarray, y: np.ndarray, fast: bool | None = None) -> np.ndarray | None:
    """Bilinear look-up in an ``(rows, cols, C)`` float32 image at pixel-index coordinates with
    OpenCV's multi-threaded ``remap``; None when OpenCV is missing or not to be used
    (:func:`_use_cv2`; the numpy gather is then used)."""
    if not _use_cv2(x.size, fast):
        return None
    return _cv2_remap(pad, x, y)


def _cv2_remap(image: np.ndarray, x: np.ndarray, y: np.ndarray, border: str = "replicate") -> np.ndarray | None:
    """Bilinear look-up in an ``(rows, cols[, C])`` float32 image at the ``M`` points ``(x, y)``
    (pixel-index coordinates, any shape) with OpenCV's ``remap``, border replicated (or wrapped,
    ``border="wrap"``): ``(M, C)`` float32, or None when OpenCV is missing or a side exceeds its
    32767-pixel limit.  The points
    are laid out as a ``(ceil(M / 1024), 1024)`` map, so any count of points is one call."""
    if max(image.shape[:2]) > 32767:
        return None
    try:
        import cv2
    except ImportError:  # pragma: no cover - OpenCV is a dependency; keep the numpy path
        return None
    m = x.size
    cols = 1024
    rows = -(-m // cols)
    mx = np.zeros(rows * cols, np.float32)
    my = np.zeros(rows * cols, np.float32)
    mx[:m] = x.reshape(-1)
    my[:m] = y.reshape(-1)
    mode = cv2.BORDER_WRAP if border == "wrap" else cv2.BORDER_REPLICATE
    out = cv2.remap(image, mx.reshape(rows, cols), my.reshape(rows, cols), cv2.INTER_LINEAR, borderMode=mode)
    c = image.shape[2] if image.ndim == 3 else 1
    return out.reshape(-1, c)[:m]


#: float64 values per band of rows in the banded passes over a source (16 MB).
_BAND_VALUES = 1 << 21


def _row_bands(rows: int, width: int):
    """``(r0, r1)`` bands of about :data:`_BAND_VALUES` float64 RGB values of ``width`` pixels."""
    step = max(1, _BAND_VALUES // max(3 * int(width), 1))
    for r0 in range(0, rows, step):
        yield r0, min(rows, r0 + step)


def _latlong_row_omega(h: int, w: int) -> np.ndarray:
    """The solid angle of each lat-long row's pixels, ``(H,)`` (the values of
    :func:`relightviewer.probe.layouts.latlong_solid_angles`, one per row)."""
    edges = np.cos(np.pi * np.arange(h + 1) / h)
    return (edges[:-1] - edges[1:]) * (2.0 * np.pi / w)


class _LatLongSource:
    """A lat-long source read in place: bilinear taps wrap across the ±180° seam and, past a pole,
    continue on the same row turned half-way round (no padded copy of the image is made)."""

    layout = "latlong"

    def __init__(self, image: np.ndarray):
        self.image = np.ascontiguousarray(image)
        self.h, self.w = image.shape[:2]
        self.flat = self.image.reshape(-1, 3)

    @property
    def pixel_angle(self) -> float:
        return math.sqrt(4 * math.pi / (self.h * self.w))

    def can_halve(self) -> bool:
        return self.h % 2 == 0 and self.w % 2 == 0 and self.h >= 2

    def halve(self, inplace: bool = False) -> _LatLongSource:
        """The exact 2 × 2 solid-angle-weighted reduction, in bands of rows; ``inplace`` writes it
        over the front of this source's own buffer (each band lands on rows already read)."""
        h, w = self.h, self.w
        om = _latlong_row_omega(h, w)[:, None].astype(np.float64)  # (H, 1)
        o = om.reshape(h // 2, 2).sum(1)[:, None, None] * 2
        n_out = (h // 2) * (w // 2) * 3
        out = (self.image.reshape(-1)[:n_out] if inplace else np.empty(n_out, np.float32)).reshape(h // 2, w // 2, 3)
        for r0, r1 in _row_bands(h // 2, 2 * w):
            band = self.image[2 * r0 : 2 * r1].astype(np.float64)
            p = (band * om[2 * r0 : 2 * r1, :, None]).reshape(r1 - r0, 2, w // 2, 2, 3).sum((1, 3))
            del band
            out[r0:r1] = (p / o[r0:r1]).astype(np.float32)
        return _LatLongSource(out)

    def sample(self, d: np.ndarray, fast: bool | None = None) -> np.ndarray:
        x, y = L.direction_to_latlong(d, self.h, self.w)
        # the former padded coordinates (one pixel of border), then back to the image's own
        x = np.mod(x, self.w) + 0.5
        y = np.clip(y, 0.0, self.h) + 0.5
        x = np.minimum(x, self.w + 0.5 - _EPS) - 1.0
        y = np.minimum(y, self.h + 0.5 - _EPS) - 1.0
        return _latlong_bilinear(self.image, x, y, fast)


def _latlong_bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray, fast: bool | None = None) -> np.ndarray:
    """Bilinear look-up in a lat-long ``image`` at pixel-index coordinates ``x ∈ [−1, W)``,
    ``y ∈ [−0.5, H − 0.5)``: ``(M, 3) float32``.  Columns wrap; a tap above row 0 (below row H − 1)
    is that row's pixel half-way round.  OpenCV's ``remap`` (border wrap) serves the points between
    the first and last row centres and two-row pole strips the rest; numpy otherwise
    (:func:`_use_cv2`)."""
    h, w = image.shape[:2]
    x = np.asarray(x).reshape(-1)
    y = np.asarray(y).reshape(-1)
    out = None
    if _use_cv2(x.size, fast) and max(h, w) <= 32767:
        out = np.empty((x.size, 3), np.float32)
        mid = (y >= 0.0) & (y <= h - 1)
        idx = np.flatnonzero(mid)
        got = _cv2_remap(image, x[idx], y[idx], border="wrap") if idx.size else np.zeros((0, 3), np.float32)
        if got is None:
            out = None
        else:
            out[idx] = got
            half = w // 2
            for sel, strip, dy in (
                (y < 0.0, (np.roll(image[0], -half, axis=0), image[0]), 1.0),
                (y > h - 1, (image[h - 1], np.roll(image[h - 1], -half, axis=0)), -(h - 1.0)),
            ):
                k = np.flatnonzero(sel)
                if k.size:
                    out[k] = _cv2_remap(np.ascontiguousarray(np.stack(strip)), x[k], y[k] + dy, border="wrap")
    if out is None:
        out = _wrap_gather(image, x, y)
    return out


def _wrap_gather(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """:func:`_latlong_bilinear` in numpy (the arithmetic of :func:`_gather_bilinear`)."""
    h, w = image.shape[:2]
    flat = image.reshape(-1, 3)
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0).astype(np.float32)[..., None]
    fy = (y - y0).astype(np.float32)[..., None]
    c0 = x0.astype(np.int64)
    r0 = y0.astype(np.int64)

    def tap(r, c):
        over = (r < 0) | (r >= h)
        return flat[np.clip(r, 0, h - 1) * w + np.where(over, c + w // 2, c) % w]

    v00, v01, v10, v11 = tap(r0, c0), tap(r0, c0 + 1), tap(r0 + 1, c0), tap(r0 + 1, c0 + 1)
    top = v00 + (v01 - v00) * fx
    bot = v10 + (v11 - v10) * fx
    return top + (bot - top) * fy


class _CubeSource:
    """A GL cube with each face padded by its neighbours' nearest texels (the padded copy is all
    it keeps: the faces are its interior, :attr:`cube`).  ``inplace``: a :func:`cube_buffer`
    cube is padded in its own buffer (and so is no longer a cube)."""

    layout = "cube"

    def __init__(self, cube: np.ndarray, inplace: bool = False):
        n = self.n = cube.shape[1]
        room = _padded_room(cube) if inplace else None
        # border texels: the nearest texel of the neighbouring face along the same direction
        k = np.arange(-1, n + 1)
        c = 2.0 * (k + 0.5) / n - 1.0
        border = np.zeros((n + 2, n + 2), dtype=bool)
        border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
        rr, cc = np.nonzero(border)
        basis = L.cube_face_basis()
        ring = np.empty((6, rr.size, 3), np.float32)
        for f in range(6):
            d = basis[f, 0] + c[cc][:, None] * basis[f, 1] + c[rr][:, None] * basis[f, 2]
            ff, col, row = L.direction_to_cube(d, n)
            col = np.clip(np.floor(col).astype(int), 0, n - 1)
            row = np.clip(np.floor(row).astype(int), 0, n - 1)
            ring[f] = cube[ff, row, col]
        if room is None:
            pad = np.empty((6, n + 2, n + 2, 3), dtype=np.float32)
            pad[:, 1:-1, 1:-1] = cube
        else:
            # each row moves to a later place in the same buffer: from the last row back, no row
            # is overwritten before it has moved
            pad = room.reshape(6, n + 2, n + 2, 3)
            for f in range(5, -1, -1):
                for r in range(n - 1, -1, -1):
                    pad[f, r + 1, 1:-1] = cube[f, r]
            del cube
        pad[:, rr, cc] = ring
        self.pad = pad.reshape(6 * (n + 2), n + 2, 3)
        self.flat = pad.reshape(-1, 3)

    @property
    def cube(self) -> np.ndarray:
        return self.pad.reshape(6, self.n + 2, self.n + 2, 3)[:, 1:-1, 1:-1]

    @property
    def pixel_angle(self) -> float:
        return math.sqrt(4 * math.pi / (6 * self.n * self.n))

    def can_halve(self) -> bool:
        return self.n % 2 == 0 and self.n >= 2

    def halve(self) -> _CubeSource:
        """The exact 2 × 2 solid-angle-weighted reduction, face by face in bands of rows (the
        float64 products of one band, not of the whole cube: 2.4 GB for 4096² faces)."""
        n = self.n
        om = L.cube_face_solid_angles(n)
        o = om.reshape(n // 2, 2, n // 2, 2).sum((1, 3))
        cube, out = self.cube, np.empty((6, n // 2, n // 2, 3), np.float32)
        for f in range(6):
            for r0, r1 in _row_bands(n // 2, 2 * n):
                band = cube[f, 2 * r0 : 2 * r1].astype(np.float64) * om[2 * r0 : 2 * r1, :, None]
                p = band.reshape(r1 - r0, 2, n // 2, 2, 3).sum((1, 3))
                out[f, r0:r1] = (p / o[r0:r1, :, None]).astype(np.float32)
        return _CubeSource(out)

    def sample(self, d: np.ndarray, fast: bool | None = None) -> np.ndarray:
        n = self.n
        face, col, row = L.direction_to_cube(d, n)
        x = np.clip(col, 0.0, n - _EPS) + 0.5
        y = np.clip(row, 0.0, n - _EPS) + 0.5
        fast = _remap(self.pad, x, y + face * (n + 2), fast)
        if fast is not None:
            return fast
        return _gather_bilinear(self.flat, n + 2, x, y, base=face.astype(np.int64) * (n + 2) * (n + 2))


class _DiskSource:
    def __init__(self, image: np.ndarray, layout: str, omega: np.ndarray | None = None):
        self.layout = layout
        self.image = image
        n = self.n = image.shape[0]
        self.omega = _solid_angles_cached(layout, n) if omega is None else omega  # shared, read-only
        # one padded copy: RGB × inside (0/1) and the inside mask; the numpy gather reads the
        # same array (a 0/1 mask makes v·m·w and (v·m)·(w·m) the same numbers)
        pre = np.zeros((n + 2, n + 2, 4), dtype=np.float32)
        inside = self.omega > 0
        pre[1:-1, 1:-1, :3] = image
        pre[1:-1, 1:-1, :3] *= inside[..., None]
        pre[1:-1, 1:-1, 3] = inside
        self.premultiplied = pre
        self.flat = pre.reshape(-1, 4)[:, :3]
        self.mask = pre.reshape(-1, 4)[:, 3]

    @property
    def pixel_angle(self) -> float:
        return math.sqrt(4 * math.pi / max(np.count_nonzero(self.omega), 1))

    def can_halve(self) -> bool:
        return self.n % 2 == 0 and self.n >= 2

    def halve(self) -> _DiskSource:
        n = self.n
        om = self.omega
        p = (self.image.astype(np.float64) * om[..., None]).reshape(n // 2, 2, n // 2, 2, 3).sum((1, 3))
        o = om.reshape(n // 2, 2, n // 2, 2).sum((1, 3))
        img = np.where(o[..., None] > 0, p / np.maximum(o, 1e-300)[..., None], 0.0).astype(np.float32)
        return _DiskSource(img, self.layout, o)

    def sample(self, d: np.ndarray, fast: bool | None = None) -> np.ndarray:
        n = self.n
        x, y = L.direction_to_disk(self.layout, d, n)
        x = np.clip(x, 0.0, n - _EPS) + 0.5
        y = np.clip(y, 0.0, n - _EPS) + 0.5
        fast = _remap(self.premultiplied, x, y, fast)
        if fast is not None:
            wsum = fast[:, 3:]
            return np.where(wsum > 1e-6, fast[:, :3] / np.maximum(wsum, 1e-6), 0.0).astype(np.float32)
        return _gather_bilinear(self.flat, n + 2, x, y, mask=self.mask)


def _make_source(image: np.ndarray, layout: str, inplace: bool = False):
    """The source for ``image``; ``inplace``: a cube may be padded in its own buffer."""
    if layout == "latlong":
        return _LatLongSource(image)
    if layout in L.DISK_LAYOUTS:
        return _DiskSource(image, layout)
    return _CubeSource(_cube_from_layout(image, layout), inplace=inplace)


# ----------------------------------------------------------------------------------------------
# Destinations: sub-sample directions and their solid-angle densities
# ----------------------------------------------------------------------------------------------


def _points(layout: str, n: int, x, y, face=None) -> tuple[np.ndarray, np.ndarray]:
    """Directions ``(..., 3)`` (not normalised) and solid-angle densities ``(...)`` of continuous
    pixel coordinates ``x, y`` (pixel centres at integer + 0.5) of a ``layout`` probe of size ``n``
    (``cube`` for the whole family; ``face`` then gives the face of every point)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if layout == "latlong":
        theta = np.pi * y / n
        phi = 2.0 * np.pi * (x / (2 * n) - 0.5)
        st = np.sin(theta)
        d = np.stack(np.broadcast_arrays(st * np.sin(phi), np.cos(theta), -st * np.cos(phi)), axis=-1)
        return d, np.abs(np.broadcast_to(st, d.shape[:-1]))
    if layout in L.DISK_LAYOUTS:
        a, b = np.broadcast_arrays(2.0 * x / n - 1.0, 1.0 - 2.0 * y / n)
        # points outside the disk are pulled onto the rim with a negligible weight, so that a
        # pixel the rim cuts always gets a value even when none of its sub-samples falls inside
        r = np.hypot(a, b)
        pull = np.where(r > 1.0 - 1e-9, (1.0 - 1e-9) / np.maximum(r, 1e-300), 1.0)
        a, b = a * pull, b * pull
        jac = np.where(r > 1.0 - 1e-9, 1e-12, L.disk_jacobian(layout, a, b) + 1e-12)
        return L._disk_ab_to_direction(layout, a, b), jac
    sc, tc = np.broadcast_arrays(2.0 * x / n - 1.0, 2.0 * y / n - 1.0)
    basis = L.cube_face_basis()[face]
    d = basis[..., 0, :] + sc[..., None] * basis[..., 1, :] + tc[..., None] * basis[..., 2, :]
    return d, (1.0 + sc * sc + tc * tc) ** -1.5


def _omega_at(layout: str, n: int, idx: np.ndarray) -> np.ndarray:
    """:func:`solid_angles` of the flat pixel indices ``idx`` only (the same values): a lat-long
    or cube's full array is 1 GiB for a 16384×8192 probe; disks come from the cached array."""
    idx = np.asarray(idx, dtype=np.int64)
    if layout == "latlong":
        return _latlong_row_omega(n, 2 * n)[idx // (2 * n)]
    if layout == "cube":
        rem = idx % (n * n)
        row, col = rem // n, rem % n
        e = 2.0 * np.arange(n + 1) / n - 1.0

        def f(i, j):  # the closed form of layouts.cube_solid_angles at corner (x_i, y_j)
            x, y = e[i], e[j]
            return np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))

        return f(col + 1, row + 1) - f(col, row + 1) - f(col + 1, row) + f(col, row)
    return _solid_angles_cached(layout, n).reshape(-1)[idx]


def _split_peaks(image: np.ndarray, layout: str, n: int, peak_ratio: float, *, inplace: bool = False):
    """Split ``image`` (layout ``layout`` of size ``n``; ``cube`` for the family) into ``base +
    peaks`` at ``peak_ratio`` × the mean radiance, in bands of rows.

    Returns ``(base, index, excess)``: the clipped image (``image`` itself when ``inplace`` or
    when nothing is clipped, else a copy), flat indices of the peak pixels and their excess
    radiance ``(K, 3)``.  At most ``1/peak_ratio`` of the sphere can exceed the threshold
    (Markov), so the peaks are few.
    """
    image = np.ascontiguousarray(image)  # (a view without alpha: copied, as every caller's is)
    width = image.shape[-2]
    rows = image.reshape(-1, width, 3)
    if layout == "latlong":
        row_omega = _latlong_row_omega(*image.shape[:2])[:, None]

        def omega(r0, r1):
            return row_omega[r0:r1]
    elif layout == "cube":  # every face has the same texel solid angles: one face's (not 6 N² float64)
        face = L.cube_face_solid_angles(n)

        def omega(r0, r1):
            return face[np.arange(r0, r1) % n]
    else:
        full = _solid_angles_cached(layout, n).reshape(-1, width)

        def omega(r0, r1):
            return full[r0:r1]

    total = 0.0
    for r0, r1 in _row_bands(rows.shape[0], width):
        total += float((rows[r0:r1].mean(axis=-1, dtype=np.float64) * omega(r0, r1)).sum())
    if not np.isfinite(peak_ratio) or total <= 0.0:
        return image, np.zeros(0, dtype=np.int64), np.zeros((0, 3), np.float32)
    level = peak_ratio * total / (4.0 * np.pi)
    found = []
    for r0, r1 in _row_bands(rows.shape[0], width):
        hot = (rows[r0:r1].max(axis=-1) > level) & (np.broadcast_to(omega(r0, r1), (r1 - r0, width)) > 0)
        found.append(np.flatnonzero(hot) + r0 * width)
    idx = np.concatenate(found)
    if idx.size == 0:
        return image, idx, np.zeros((0, 3), np.float32)
    flat = image.reshape(-1, 3)
    excess = np.maximum(flat[idx] - np.float32(level), 0.0)
    base = image if inplace else image.copy()
    base.reshape(-1, 3)[idx] -= excess
    return base, idx, excess


def _dst_flat_index(d: np.ndarray, layout: str, n: int) -> np.ndarray:
    """Flat index of the pixel of a ``layout`` probe of size ``n`` that contains each direction."""
    if layout == "latlong":
        xd, yd = L.direction_to_latlong(d, n)
        return np.clip(np.floor(yd), 0, n - 1).astype(np.int64) * (2 * n) + np.mod(np.floor(xd).astype(np.int64), 2 * n)
    elif layout in L.DISK_LAYOUTS:
        xd, yd = L.direction_to_disk(layout, d, n)
        return np.clip(np.floor(yd), 0, n - 1).astype(np.int64) * n + np.clip(np.floor(xd), 0, n - 1).astype(np.int64)
    else:
        fd, xd, yd = L.direction_to_cube(d, n)
        return (
            fd.astype(np.int64) * n * n
            + np.clip(np.floor(yd), 0, n - 1).astype(np.int64) * n
            + np.clip(np.floor(xd), 0, n - 1).astype(np.int64)
        )


def _face_row_col(idx: np.ndarray, layout: str, n: int) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """Face (None outside ``"cube"``), row and column of the flat pixel indices ``idx`` of a
    ``layout`` image of size ``n`` (the flat order of :func:`layout_shape`)."""
    if layout == "cube":
        face, rem = np.divmod(idx, n * n)
        row, col = np.divmod(rem, n)
        return face, row, col
    width = 2 * n if layout == "latlong" else n
    row, col = np.divmod(idx, width)
    return None, row, col


def _near_peaks(idx, src_layout, n_src, dst_layout, n_dst, rot) -> np.ndarray:
    """Output pixels (flat indices) that see source pixels ``idx`` or their neighbours."""
    off = np.array([-1.0, -0.5, 0.0, 0.5, 1.0]) + 0.5
    ox, oy = (q.reshape(-1) for q in np.meshgrid(off, off))
    face, row, col = _face_row_col(idx, src_layout, n_src)
    x = np.clip(col[:, None] + ox[None, :], 0.0, (2 * n_src if src_layout == "latlong" else n_src) - 1e-9)
    y = np.clip(row[:, None] + oy[None, :], 0.0, n_src - 1e-9)
    d, _ = _points(src_layout, n_src, x, y, None if face is None else np.broadcast_to(face[:, None], x.shape))
    d = d.reshape(-1, 3)
    if rot is not None:
        d = rotate_directions(d, rot)
    return np.unique(_dst_flat_index(d, dst_layout, n_dst))


def _splat_peaks(idx, excess, src_layout, n_src, dst_layout, n_dst, rot, k: int) -> np.ndarray:
    """Conservative splatting of peak pixels into the output: every peak pixel is cut into
    ``k × k`` sub-pixels, each carrying its exact share of ``excess × Ω`` to the output pixel that
    contains its direction, divided by that pixel's solid angle.  Σ L Ω is conserved exactly.

    Returns ``(hit, radiance)``: the sorted flat output indices that receive power and the
    radiance ``(len(hit), 3) float64`` added to each (the rest of the output gets nothing)."""
    if idx.size == 0:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    src_omega = _omega_at(src_layout, n_src, idx)
    off = (np.arange(k) + 0.5) / k
    ox = np.tile(off, k)
    oy = np.repeat(off, k)
    face, row, col = _face_row_col(idx, src_layout, n_src)
    x = col[:, None] + ox[None, :]
    y = row[:, None] + oy[None, :]
    d, jac = _points(src_layout, n_src, x, y, None if face is None else np.broadcast_to(face[:, None], x.shape))
    share = jac / np.maximum(jac.sum(axis=1, keepdims=True), 1e-300)
    power = (excess.astype(np.float64) * src_omega[:, None])[:, None, :] * share[..., None]  # (K, k², 3)
    d = d.reshape(-1, 3)
    if rot is not None:
        d = rotate_directions(d, rot)  # the feature at d moves to R d
    flat = _dst_flat_index(d, dst_layout, n_dst)
    p = power.reshape(-1, 3)
    hit, inverse = np.unique(flat, return_inverse=True)
    acc = np.stack([np.bincount(inverse, weights=p[:, c], minlength=hit.size) for c in range(3)], axis=-1)
    # a sub-pixel can only land in a pixel that overlaps the disk, so its solid angle is > 0
    return hit, acc / np.maximum(_omega_at(dst_layout, n_dst, hit), 1e-300)[:, None]


def _default_size(layout: str, src_layout: str, src_size: int) -> int:
    """Output size with the input's resolution on the horizon (pixels per 90°: lat-long H/2,
    cube face N, disk N/4), so powers of two stay powers of two."""

    def per_quarter(lay):
        return 0.5 if lay == "latlong" else 0.25 if lay in L.DISK_LAYOUTS else 1.0

    return max(1, round(src_size * per_quarter(src_layout) / per_quarter(layout)))


def sample_probe(image, layout: str, directions, *, rotation=None) -> np.ndarray:
    """Bilinear radiance of a probe along ``directions (..., 3)``; returns ``(..., 3) float32``.

    Wraps across lat-long seams, poles and cube face edges.  With ``rotation`` (yaw, pitch, roll)
    the probe is rotated first (see :mod:`relightviewer.probe.rotation`).
    """
    a = check_probe(image, layout)
    d = np.asarray(directions, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise ShapeMismatchError(f"directions must have shape (..., 3), not {d.shape}")
    if rotation is not None:
        d = rotate_directions(d, rotation_matrix(*rotation).T)
    src = _make_source(a, layout)
    flat = d.reshape(-1, 3)
    return src.sample(flat).reshape(d.shape[:-1] + (3,)).astype(np.float32)


def convert_probe(
    image,
    src: str,
    dst: str,
    size: int | None = None,
    rotation: tuple[float, float, float] | None = None,
    progress: ProgressFn | None = None,
    *,
    supersample: int | None = None,
    peak_ratio: float = 16.0,
    refine_bright: bool = True,
    chunk: int = 1 << 20,
    finite: str = "raise",
    overwrite_input: bool = False,
) -> np.ndarray:
    """Convert a light probe from layout ``src`` to layout ``dst``.

    Parameters
    ----------
    image : array
        The probe in layout ``src`` (see the module table); float or integer pixels (taken as
        values, :mod:`relightviewer.validate`), 3 or 4 channels (alpha is dropped).
    src, dst : str
        Layout names from :data:`LAYOUTS`.
    size : int, optional
        Output size: lat-long height, cube face side, disk side.  Default: the input's
        resolution on the horizon (lat-long H ↔ cube face H/2 ↔ disk 2H).
    rotation : (yaw, pitch, roll), optional
        Degrees; rotates the probe (:mod:`relightviewer.probe.rotation`).
    progress : callable, optional
        ``progress(fraction, message)``.
    supersample : int, optional
        Sub-samples per output pixel side; default from the source/output resolution ratio
        (1 when clearly upsampling, else 2–4 after the exact 2× area reductions).
    peak_ratio : float
        Pixels brighter than ``peak_ratio`` × the probe's mean radiance (a sun, a lamp) keep the
        excess out of the filtered gather: it is splatted conservatively (each source sub-pixel's
        power into the output pixel that contains it), which conserves their power exactly.
        ``inf`` disables the split.
    refine_bright : bool
        Re-gather the output pixels next to peak pixels with 4× denser sub-samples (the
        clipped plateau left in the filtered part is where its quadrature error concentrates).
    chunk : int
        Look-ups per vectorised batch (memory knob).
    finite : {"raise", "repair", "allow"}
        NaN / inf policy for ``image`` (:mod:`relightviewer.validate`): an error by default;
        ``"allow"`` when the caller has already checked it (no second scan).
    overwrite_input : bool
        ``image`` (a float32 array the caller no longer needs) may be overwritten: the peaks are
        clipped and a lat-long source reduced in its own buffer, so a 16384×8192 probe (1.5 GiB)
        is converted without a second copy of it.

    Returns
    -------
    (…) float32
        The probe in layout ``dst``: ``(H, 2H, 3)``, ``(N, N, 3)``, ``(6, N, N, 3)`` or the
        cross / strip image.  Pixels outside the disk of angular / mirror-ball outputs and the
        empty tiles of crosses are 0.

    Examples
    --------
    >>> import numpy as np
    >>> ll = np.ones((32, 64, 3), np.float32)
    >>> convert_probe(ll, "latlong", "cube", size=16).shape
    (6, 16, 16, 3)
    """
    conv = convert_probe_bands(image, src, dst, size, rotation, progress, supersample=supersample,
                               peak_ratio=peak_ratio, refine_bright=refine_bright, chunk=chunk, finite=finite,
                               overwrite_input=overwrite_input)  # fmt: skip
    return conv.full()


def convert_probe_bands(image, src: str, dst: str, size: int | None = None, rotation=None,
                        progress: ProgressFn | None = None, **options):
    """:func:`convert_probe` prepared but not run: an object whose ``bands(rows=None, face=None)``
    yields the output's rows from the top, ``(k, W, 3) float32`` (a face's rows for ``cube`` /
    ``faces``), ``full()`` the whole output and ``file_shape()`` its shape — so a large output is
    written band by band (:func:`relightviewer.probe.io.write_probe_bands`) in the memory of the
    input and one band.  ``options`` are those of :func:`convert_probe`."""
    finite = options.pop("finite", "raise")
    overwrite = options.pop("overwrite_input", False)
    check_layout(dst)
    a = check_probe(image, src, finite=finite)
    del image
    n_src = probe_size(a.shape, src)
    n = _default_size(dst, src, n_src) if size is None else int(size)
    if n < 1:
        raise InputError(f"output size must be a positive integer, not {size}")
    rot = None
    if rotation is not None:
        rot = rotation_matrix(*rotation)
        if np.allclose(rot, np.eye(3), atol=1e-15):
            rot = None

    # lossless cube-family rearrangement
    if src in CUBE_FAMILY and dst in CUBE_FAMILY and n == n_src and rot is None:
        report(progress, 1.0, "rearranged cube faces")
        return _Ready(_cube_to_layout(_cube_from_layout(a, src), dst), dst, n)
    if src == dst and n == n_src and rot is None:
        report(progress, 1.0, "nothing to do")
        return _Ready(a if overwrite else a.copy(), dst, n)
    return _Conversion(a, src, dst, n_src, n, rot, progress, supersample=options.pop("supersample", None),
                       peak_ratio=options.pop("peak_ratio", 16.0), refine_bright=options.pop("refine_bright", True),
                       chunk=options.pop("chunk", 1 << 20), inplace=overwrite)  # fmt: skip


class _Bands:
    """What :func:`convert_probe_bands` returns: ``full()``, ``file_shape()``, ``bands()``."""

    dst: str
    n: int

    def file_shape(self) -> tuple[int, ...]:
        """Shape of the output as :func:`convert_probe` returns it (``(6, N, N, 3)`` for faces)."""
        return layout_shape(self.dst, self.n)

    def _band_rows(self, rows: int | None, face: int | None) -> tuple[int, int, int]:
        if self.dst in ("cube", "faces"):
            if face is None:
                raise InputError("a cube's bands are those of one face: give face=0..5")
            height, width = self.n, self.n
        else:
            height, width = self.file_shape()[:2]
        return height, width, max(1, int(rows) if rows is not None else (4 << 20) // (3 * width))

    def file_pixels(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The output's pixels at ``rows, cols`` (equal-shaped integer arrays) of its file image —
        the layout as laid out, the ``(6N, N)`` stack of the faces for ``cube`` / ``faces`` —
        ``(rows.shape + (3,)) float32``, bit for bit the values of :meth:`full` (metering an
        8-bit output's exposure before its bands are made, :mod:`relightviewer.probe.io`)."""
        raise NotImplementedError

    def release(self) -> None:
        """Drop the source and the prepared data once the last band is made (an 8-bit output is
        then encoded in the memory the source held)."""


def _tile_map_at(forward: str, right: str, up: str, n: int, i: np.ndarray, j: np.ndarray):
    """:func:`relightviewer.probe.layouts.tile_index_maps` (``face, rows, cols``) at tile pixels
    ``(i, j)`` only: each map is one of ``j``, ``n−1−j``, ``i``, ``n−1−i`` (a signed permutation
    of the face axes), read off the 2 × 2 maps."""
    face, rows2, cols2 = L.tile_index_maps(forward, right, up, 2)
    i2, j2 = np.mgrid[0:2, 0:2]

    def same(m2):
        for small, big in ((j2, j), (1 - j2, n - 1 - j), (i2, i), (1 - i2, n - 1 - i)):
            if np.array_equal(m2, small):
                return big
        raise AssertionError("a tile map that is no signed permutation")

    return face, same(rows2), same(cols2)


def _tile_band_maps(forward: str, right: str, up: str, n: int, r0: int, r1: int):
    """Rows ``r0:r1`` of :func:`relightviewer.probe.layouts.tile_index_maps` (``face, rows,
    cols``, each ``(r1 - r0, n)``) without the two full ``(n, n)`` maps (268 MB for n = 4096).

    (:func:`_tile_map_at` of the band's pixels)."""
    i, j = np.mgrid[r0:r1, 0:n]
    return _tile_map_at(forward, right, up, n, i, j)


class _Ready(_Bands):
    """An output computed whole (a lossless rearrangement, or nothing to do), served in bands."""

    def __init__(self, out: np.ndarray, dst: str, n: int):
        self.out, self.dst, self.n = out, dst, n

    def full(self) -> np.ndarray:
        return self.out

    def file_pixels(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        image = self.out.reshape(-1, self.out.shape[-2], 3)
        return image[np.asarray(rows), np.asarray(cols)]

    def release(self) -> None:
        self.out = None

    def bands(self, rows: int | None = None, face: int | None = None):
        height, _, rows = self._band_rows(rows, face)
        image = self.out if face is None else self.out[face]
        for r0 in range(0, height, rows):
            yield image[r0 : r0 + rows]


class _Conversion(_Bands):
    """One resampling from layout ``src`` to ``dst`` (the work of :func:`convert_probe`), able to
    produce any set of output pixels: all of them (:meth:`full`) or a file's rows band by band
    (:meth:`bands`, so that a large output is written without being held).

    Prepared once: the peaks split off (:func:`_split_peaks`), the source reduced by exact
    2 × 2 area filters, the output pixels near the peaks and the peaks' splatted radiance.
    """

    def __init__(self, a, src, dst, n_src, n, rot, progress, *, supersample, peak_ratio, refine_bright, chunk,
                 inplace=False):  # fmt: skip
        self.src, self.dst, self.n, self.rot, self.progress = src, dst, n, rot, progress
        inner = self.inner = "cube" if dst in CUBE_FAMILY else dst
        report(progress, 0.0, f"preparing {src} source")
        inner_src = "cube" if src in CUBE_FAMILY else src
        a_in = _cube_from_layout(a, src) if src in CUBE_FAMILY else a
        base, peak_idx, peak_excess = _split_peaks(a_in, inner_src, n_src, peak_ratio, inplace=inplace)
        private = inplace or a_in is not a  # (a cube laid out from a cross is this conversion's own)
        del a, a_in
        source = _make_source(base, inner_src, inplace=private)
        del base
        src_angle = source.pixel_angle
        if inner == "latlong":
            dst_angle = math.sqrt(4 * math.pi / (2 * n * n))
        elif inner in L.DISK_LAYOUTS:
            dst_angle = 4.0 / n
        else:
            dst_angle = math.sqrt(4 * math.pi / (6 * n * n))
        # exact 2× area reductions while the source stays at least twice as fine as the output
        # (a lat-long written over its own buffer when the input may be overwritten)
        while source.pixel_angle * 4.0 <= dst_angle and source.can_halve():
            source = source.halve(inplace=True) if inplace and inner_src == "latlong" else source.halve()
        self.source = source
        ratio = dst_angle / source.pixel_angle
        if supersample is None:
            # plain bilinear only when clearly upsampling; at about equal resolution (a rotation)
            # 2 × 2 sub-samples keep the power of sharp features
            s = 1 if ratio < 0.7 else min(max(2, int(math.ceil(2.0 * ratio))), 8)
        else:
            s = int(supersample)
            if s < 1:
                raise InputError(f"supersample must be ≥ 1, not {supersample}")
        self.s, self.chunk_arg = s, int(chunk)
        self.shape = layout_shape(inner, n)[:-1]
        self.total = int(np.prod(self.shape))
        self.chunk = max(1024, int(chunk) // (s * s))
        self.near = np.zeros(0, np.int64)
        self.s_hi = min(max(4 * s, 8), 16)
        if refine_bright and peak_idx.size:
            # output pixels within a source pixel of a clipped peak (a sun's plateau in the base)
            # get denser sub-samples: the gather's quadrature error concentrates there
            self.near = _near_peaks(peak_idx, inner_src, n_src, inner, n, rot)
        self.hit, self.splat = np.zeros(0, np.int64), np.zeros((0, 3))
        if peak_idx.size:
            k = min(max(2, int(math.ceil(2.0 * src_angle / dst_angle))), 16)
            # at most ~2 M sub-pixels however many peak pixels there are
            k = max(1, min(k, int(math.sqrt(2e6 / peak_idx.size))))
            self.hit, self.splat = _splat_peaks(peak_idx, peak_excess, inner_src, n_src, inner, n, rot, k)

    def _gathered(self, flat: np.ndarray, s: int, fast: bool | None = None) -> np.ndarray:
        return _gather(self.source, self.inner, self.n, self.shape, flat, s, self.rot, fast)

    @property
    def _near_step(self) -> int:
        """Output pixels per batch of the denser re-gather near the peaks (in :meth:`full`)."""
        return max(256, self.chunk_arg * self.s * self.s // (self.s_hi * self.s_hi))

    def _gather_as_full(self, flat: np.ndarray, pos: np.ndarray, step: int, count: int, s: int) -> np.ndarray:
        """:meth:`_gathered` of output pixels ``flat`` with the look-up path :meth:`full` takes
        for them: ``pos`` is each one's place in a pass of ``count`` items that :meth:`full` runs
        in batches of ``step``, and a batch of at least :data:`_FAST_POINTS` goes to OpenCV
        (whose taps differ from numpy's in the 5th digit) — so any subset of the output, a
        band or a handful of pixels, has bit for bit the values of the whole output."""
        start = (pos // step) * step
        fast = np.minimum(step, count - start) >= _FAST_POINTS
        out = np.empty((flat.size, 3), np.float32)
        for flag in (True, False):
            sel = np.flatnonzero(fast == flag)
            for k0 in range(0, sel.size, step):
                idx = sel[k0 : k0 + step]
                out[idx] = self._gathered(flat[idx], s, flag)
        return out

    def _finish(self, flat: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Add the splatted peaks and zero what lies outside a disk, for output pixels ``flat``."""
        if self.hit.size:
            pos = np.minimum(np.searchsorted(self.hit, flat), self.hit.size - 1)
            got = self.hit[pos] == flat
            values[got] += self.splat[pos[got]].astype(np.float32)
        if self.inner in L.DISK_LAYOUTS:
            # Pixels wholly outside the disk are 0 (a geometric test: the closed-form solid angles
            # leave ~1e-16 sr of rounding there, so "Ω > 0" let 33 % of them through).
            row, col = np.divmod(flat, self.n)
            c = 2.0 * (np.arange(self.n) + 0.5) / self.n - 1.0
            h = 1.0 / self.n  # half a pixel in normalised units
            a, b = c[col], -c[row]
            values[np.hypot(np.maximum(np.abs(a) - h, 0.0), np.maximum(np.abs(b) - h, 0.0)) >= 1.0] = 0.0
        return values

    def pixels(self, flat: np.ndarray) -> np.ndarray:
        """Output pixels ``flat`` (flat indices of the inner layout, ``(6, N, N)`` for the cube
        family): ``(len(flat), 3) float32``, as :meth:`full` has them."""
        flat = np.asarray(flat, dtype=np.int64).reshape(-1)
        out = self._gather_as_full(flat, flat, self.chunk, self.total, self.s)
        if self.near.size:
            sel = np.flatnonzero(np.isin(flat, self.near))
            if sel.size:
                pos = np.searchsorted(self.near, flat[sel])
                out[sel] = self._gather_as_full(flat[sel], pos, self._near_step, self.near.size, self.s_hi)
        return self._finish(flat, out)

    def full(self) -> np.ndarray:
        """The whole output in layout ``dst``."""
        out = np.empty((self.total, 3), dtype=np.float32)
        n_chunks = -(-self.total // self.chunk)
        for ci, k0 in enumerate(range(0, self.total, self.chunk)):
            flat = np.arange(k0, min(k0 + self.chunk, self.total))
            out[flat] = self._gathered(flat, self.s)
            report(self.progress, 0.9 * (ci + 1) / n_chunks, f"resampling {self.src} → {self.dst}")
        if self.near.size:
            step = self._near_step
            for k0 in range(0, self.near.size, step):
                idx = self.near[k0 : k0 + step]
                out[idx] = self._gathered(idx, self.s_hi)
        report(self.progress, 1.0, f"resampling {self.src} → {self.dst}")
        out = self._finish(np.arange(self.total), out) if self.inner in L.DISK_LAYOUTS else self._splat_into(out)
        out = out.reshape(self.shape + (3,))
        if self.dst in L.CUBE_FILE_LAYOUTS:
            out = _cube_to_layout(out, self.dst)
        return out

    def file_pixels(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        rows, cols = np.broadcast_arrays(np.asarray(rows, np.int64), np.asarray(cols, np.int64))
        n = self.n
        out = np.zeros(rows.shape + (3,), np.float32)
        if self.dst in L.CUBE_FILE_LAYOUTS:  # tile by tile; the empty tiles of a cross stay 0
            _, tiles = L.CUBE_FILE_LAYOUTS[self.dst]
            for tr, tc, f, r, u in tiles:
                m = (rows // n == tr) & (cols // n == tc)
                if m.any():
                    fi, rr, cc = _tile_map_at(f, r, u, n, rows[m] - tr * n, cols[m] - tc * n)
                    out[m] = self.pixels(fi * n * n + rr * n + cc)
            return out
        width = self.shape[-1]  # the (6N, N) stack of a cube's faces is its flat order too
        return self.pixels(rows * width + cols).reshape(out.shape)

    def release(self) -> None:
        self.source = self.near = self.hit = self.splat = None

    def _splat_into(self, out: np.ndarray) -> np.ndarray:
        if self.hit.size:
            out[self.hit] += self.splat.astype(np.float32)
        return out

    def bands(self, rows: int | None = None, face: int | None = None):
        """The output's rows from the top in bands of ``rows`` (default: about 16 MB of them):
        ``(k, W, 3) float32`` arrays of the file image (a cross or strip as laid out, a disk or a
        lat-long), or of GL face ``face`` for ``cube`` / ``faces``."""
        n = self.n
        height, width, rows = self._band_rows(rows, face)
        tiles = None
        if self.dst in L.CUBE_FILE_LAYOUTS:
            _, tiles = L.CUBE_FILE_LAYOUTS[self.dst]
        r0 = 0
        while r0 < height:
            r1 = min(height, r0 + rows)
            if tiles is not None:
                tr = r0 // n
                r1 = min(r1, (tr + 1) * n)  # a band stays within one row of tiles
                band = np.zeros((r1 - r0, width, 3), np.float32)
                for t_row, tc, f, r, u in tiles:
                    if t_row != tr:
                        continue
                    fi, rr, cc = _tile_band_maps(f, r, u, n, r0 - tr * n, r1 - tr * n)
                    flat = fi * n * n + rr * n + cc
                    band[:, tc * n : (tc + 1) * n] = self.pixels(flat).reshape(r1 - r0, n, 3)
            else:
                off = 0 if face is None else face * n * n
                band = self.pixels(np.arange(off + r0 * width, off + r1 * width)).reshape(r1 - r0, width, 3)
            done = r1 / height if face is None else (face + r1 / height) / 6.0
            report(self.progress, done, f"resampling {self.src} → {self.dst}")
            yield band
            r0 = r1


def _gather(source, inner: str, n: int, shape, flat: np.ndarray, s: int, rot, fast: bool | None = None) -> np.ndarray:
    """Solid-angle-weighted mean of ``s × s`` stratified bilinear sub-samples over each output
    pixel ``flat`` (flat indices into ``shape``); ``(len(flat), 3) float32``.  ``fast``: the
    look-ups' path (:func:`_use_cv2`)."""
    rows, xc = np.divmod(flat, shape[-1])
    xc = xc + 0.5
    fc = None
    if inner == "cube":
        fc, rows = np.divmod(rows, n)
    yc = rows + 0.5
    if s == 1:
        d, _ = _points(inner, n, xc, yc, fc)
        if rot is not None:
            d = rotate_directions(d, rot.T)
        return source.sample(d, fast)
    offsets = (np.arange(s) + 0.5) / s - 0.5
    acc = np.zeros((xc.size, 3), dtype=np.float64)
    wsum = np.zeros(xc.size, dtype=np.float64)
    for oy in offsets:
        for ox in offsets:
            d, w = _points(inner, n, xc + ox, yc + oy, fc)
            if rot is not None:
                d = rotate_directions(d, rot.T)
            w = np.asarray(w, dtype=np.float64)
            acc += source.sample(d, fast) * w[:, None]
            wsum += w
    np.divide(acc, wsum[:, None], out=acc, where=wsum[:, None] > 0)
    acc[wsum <= 0] = 0.0
    return acc.astype(np.float32)


def rotate_probe(image, layout: str, rotation, progress: ProgressFn | None = None) -> np.ndarray:
    """Rotate a probe in place of its layout (same layout and size)."""
    return convert_probe(image, layout, layout, size=layout_size(image, layout), rotation=rotation, progress=progress)


def to_latlong(image, layout: str, height: int | None = None, **kwargs) -> np.ndarray:
    """Convert any layout to a ``(H, 2H, 3)`` lat-long (see :func:`convert_probe`)."""
    return convert_probe(image, layout, "latlong", size=height, **kwargs)


def to_cube(image, layout: str, size: int | None = None, **kwargs) -> np.ndarray:
    """Convert any layout to a ``(6, N, N, 3)`` GL cube (see :func:`convert_probe`)."""
    return convert_probe(image, layout, "cube", size=size, **kwargs)
