"""OpenEXR's environment-map conventions (``ImfEnvmap.h`` / ``ImfEnvmap.cpp``) in this project's frame.

A ``.exr`` file that carries the ``envmap`` attribute says what its pixels mean: OpenEXR defines the
direction of every pixel (``LatLongMap::direction`` / ``CubeMap::direction``) and the pixel of
every direction (``pixelPosition``).  This module implements those definitions (written from
the reference, not translated from it) and the resampling between them and the layouts of
:mod:`relightviewer.probe.layouts`, which :mod:`relightviewer.probe.io` applies at the file
boundary: a tagged file is resampled onto this project's pixel grid when it is read, and onto
OpenEXR's when a tagged file is written.

Frames
    OpenEXR's lat-long centre (latitude 0, longitude 0) is its +Z; ours is −Z.  Both show the
    same picture: OpenEXR's frame is ours turned 180° about +Y, ``(x, y, z)_exr = (−x, y, −z)``.
    Every function here takes and returns directions in *our* frame.

Lat-long (``ENVMAP_LATLONG``), a ``W × H`` data window, pixel ``(x, y)`` (integers are pixel centres)
    ``latitude = π (1/2 − y/(H − 1))`` and ``longitude = 2π (1/2 − x/(W − 1))`` (0 for a one-pixel
    axis), ``d_exr = (sin lon cos lat, sin lat, cos lon cos lat)``.  The first and last rows are
    the zenith and the nadir themselves and the first and last columns are both the ±π meridian
    (behind the viewer).  Ours puts pixel centres half a pixel inside: ``θ = π (y + 0.5)/H``,
    ``φ = 2π ((x + 0.5)/W − 1/2)``.  The two grids agree at the image centre and drift apart by up
    to half a pixel towards the seam and the poles.

Cube (``ENVMAP_CUBE``), an ``N × 6N`` image
    Six ``N × N`` faces stacked from the top in OpenEXR's order +X, −X, +Y, −Y, +Z, −Z of its frame
    (our −X, +X, +Y, −Y, −Z, +Z: the ``strip`` tiles of :data:`~relightviewer.probe.layouts.CUBE_FILE_LAYOUTS`,
    whose orientations are OpenEXR's).  Within a face, pixel ``k`` sits at ``2k/(N − 1) − 1`` on the
    face plane: the first and last pixels lie *on* the cube's edges (each edge direction is stored
    by both faces that meet there).  Ours (every cube layout here) has texel centres at
    ``2(k + 0.5)/N − 1``.

Resampling is separable linear interpolation (no overshoot: HDR peaks stay positive), along
each axis of the lat-long and within each face; writing a cube fills the face borders from the
neighbouring faces, and writing a lat-long sets its pole rows to the mean of the ring next to
the pole.  Large images are processed in bands (read: in place).

References
----------
OpenEXR, ``src/lib/OpenEXR/ImfEnvmap.h`` and ``ImfEnvmap.cpp`` (Industrial Light & Magic, the
OpenEXR contributors; BSD-3-Clause), ``LatLongMap`` and ``CubeMap``.
"""

from __future__ import annotations

import numpy as np

from relightviewer.probe import layouts as L

__all__ = [
    "latlong_directions",
    "direction_to_latlong",
    "strip_directions",
    "direction_to_strip",
    "latlong_from_imf",
    "latlong_to_imf",
    "latlong_bands_to_imf",
    "strip_from_imf",
    "convert_envmap_bands",
    "direct_envmap_size",
    "strip_to_imf",
    "strip_ring_positions",
    "strip_bands_to_imf",
    "sample_envmap",
    "convert_envmap",
    "default_size",
    "resolution_ratio",
    "ENVMAP_OF",
]

_FLIP = np.array([-1.0, 1.0, -1.0])  # our frame <-> OpenEXR's (an involution)
_BAND = 1 << 21  # values per processing band (about 8 MB of float32)


def _fraction(k: np.ndarray, n: int) -> np.ndarray:
    """OpenEXR's ``(p − min) / (max − min)`` of pixel positions ``k`` on an axis of ``n`` pixels."""
    return np.asarray(k, dtype=np.float64) / (n - 1) if n > 1 else np.full(np.shape(k), 0.5)


# ---------------------------------------------------------------------------------------------
# Lat-long
# ---------------------------------------------------------------------------------------------


def latlong_directions(height: int, width: int | None = None) -> np.ndarray:
    """Unit directions (our frame) of the pixels of an OpenEXR lat-long: ``(H, W, 3) float64``."""
    width = 2 * height if width is None else width
    lat = np.pi * (0.5 - _fraction(np.arange(height), height))[:, None]
    lon = 2.0 * np.pi * (0.5 - _fraction(np.arange(width), width))[None, :]
    d = np.empty((height, width, 3))
    d[..., 0] = np.sin(lon) * np.cos(lat)
    d[..., 1] = np.broadcast_to(np.sin(lat), (height, width))
    d[..., 2] = np.cos(lon) * np.cos(lat)
    return d * _FLIP


def direction_to_latlong(d, height: int, width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """OpenEXR pixel positions ``(x, y)`` (integers are pixel centres) of directions ``(..., 3)``."""
    width = 2 * height if width is None else width
    e = np.asarray(d, dtype=np.float64) * _FLIP
    lat = np.arctan2(e[..., 1], np.hypot(e[..., 0], e[..., 2]))
    lon = np.arctan2(e[..., 0], e[..., 2])  # atan2(0, 0) = 0, OpenEXR's choice at the poles
    return (0.5 - lon / (2.0 * np.pi)) * (width - 1), (0.5 - lat / np.pi) * (height - 1)


# ---------------------------------------------------------------------------------------------
# Cube (vertical strip)
# ---------------------------------------------------------------------------------------------

# Per OpenEXR face (+X, -X, +Y, -Y, +Z, -Z of its frame): the axis the face is on, the axes of
# positionInFace (x, y), and how pixelPosition lays them out in the face's tile:
# (column = p.x or p.y, flipped?), (row = p.x or p.y, flipped?).
_IMF_FACES = (
    # axis, sign, px_axis, py_axis, column from, column flipped, row from, row flipped
    (0, +1, 1, 2, "y", False, "x", True),
    (0, -1, 1, 2, "y", True, "x", True),
    (1, +1, 0, 2, "x", False, "y", True),
    (1, -1, 0, 2, "x", False, "y", False),
    (2, +1, 0, 1, "x", True, "y", True),
    (2, -1, 0, 1, "x", False, "y", True),
)


def strip_directions(size: int) -> np.ndarray:
    """Unit directions (our frame) of the pixels of an OpenEXR cube envmap: ``(6N, N, 3) float64``."""
    n = int(size)
    out = np.empty((6, n, n, 3))
    rows, cols = np.mgrid[0:n, 0:n]
    for f, (axis, sign, ax_x, ax_y, col_from, col_flip, row_from, row_flip) in enumerate(_IMF_FACES):
        col = (n - 1) - cols if col_flip else cols
        row = (n - 1) - rows if row_flip else rows
        p = {col_from: col, row_from: row}
        e = np.zeros((n, n, 3))
        e[..., axis] = sign
        e[..., ax_x] = 2.0 * _fraction(p["x"], n) - 1.0 if n > 1 else 0.0
        e[..., ax_y] = 2.0 * _fraction(p["y"], n) - 1.0 if n > 1 else 0.0
        out[f] = e / np.linalg.norm(e, axis=-1, keepdims=True) * _FLIP
    return out.reshape(6 * n, n, 3)


def _strip_position(d, n: int, centres: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face (OpenEXR order), column and row within the face's tile of directions ``(..., 3)``."""
    e = np.asarray(d, dtype=np.float64) * _FLIP
    a = np.abs(e)
    on_x = (a[..., 0] >= a[..., 1]) & (a[..., 0] >= a[..., 2])
    on_y = ~on_x & (a[..., 1] >= a[..., 2])
    axis = np.where(on_x, 0, np.where(on_y, 1, 2))
    major = np.maximum(np.take_along_axis(a, axis[..., None], axis=-1)[..., 0], 1e-300)
    positive = np.take_along_axis(e, axis[..., None], axis=-1)[..., 0] > 0
    face = 2 * axis + (~positive).astype(np.int64)
    # positionInFace: the two other axes in order, over |major|, mapped onto the face's pixels
    if centres == "imf":
        scale, offset = 0.5 * (n - 1), 0.0
    elif centres == "texel":
        scale, offset = 0.5 * n, -0.5
    else:
        raise ValueError(f"centres must be 'imf' or 'texel', not {centres!r}")
    p = {
        "x": (np.where(axis == 0, e[..., 1], e[..., 0]) / major + 1.0) * scale + offset,
        "y": (np.where(axis == 2, e[..., 1], e[..., 2]) / major + 1.0) * scale + offset,
    }
    col = np.empty_like(p["x"])
    row = np.empty_like(p["x"])
    for f, (_, _, _, _, col_from, col_flip, row_from, row_flip) in enumerate(_IMF_FACES):
        m = face == f
        col[m] = (n - 1) - p[col_from][m] if col_flip else p[col_from][m]
        row[m] = (n - 1) - p[row_from][m] if row_flip else p[row_from][m]
    return face, col, row


def direction_to_strip(d, size: int, centres: str = "imf") -> tuple[np.ndarray, np.ndarray]:
    """Pixel positions ``(x, y)`` in a ``N × 6N`` strip of directions ``(..., 3)``.

    ``centres="imf"``: OpenEXR's ``faceAndPixelPosition`` + ``pixelPosition`` (integers are pixel
    centres; face pixels span the face edge to edge).  ``centres="texel"``: the same faces with
    this project's texel centres (``2(k + 0.5)/N − 1``), the grid of the ``strip`` layout.
    Faces are chosen as OpenEXR chooses them (ties go to X, then Y).
    """
    n = int(size)
    face, col, row = _strip_position(d, n, centres)
    return col, face * n + row


# ---------------------------------------------------------------------------------------------
# Resampling between OpenEXR's grids and ours
# ---------------------------------------------------------------------------------------------


def _taps(c: np.ndarray, last: int) -> tuple[np.ndarray, np.ndarray]:
    """Left tap and weight of the right tap of linear interpolation at positions ``c`` in ``[0, last]``."""
    i0 = np.clip(np.floor(c), 0, max(last - 1, 0)).astype(np.int64)
    return i0, (c - i0)[:, None]


def _from_imf_axis(n: int) -> tuple[np.ndarray, np.ndarray]:
    """OpenEXR positions of our pixel centres on an axis of ``n`` pixels (taps into ``[0, n − 1]``)."""
    return _taps((np.arange(n) + 0.5) / n * (n - 1), n - 1)


def _lerp(a: np.ndarray, i0: np.ndarray, w: np.ndarray, axis: int, i1: np.ndarray | None = None) -> np.ndarray:
    """``a[i0] (1 − w) + a[i1] w`` along ``axis`` (``i1 = i0 + 1`` clipped to the axis)."""
    if i1 is None:
        i1 = np.minimum(i0 + 1, a.shape[axis] - 1)
    shape = [1] * a.ndim
    shape[axis] = -1
    w = w.reshape(shape).astype(np.float32)
    lo = np.take(a, i0, axis=axis)
    return lo + (np.take(a, i1, axis=axis) - lo) * w


def _band_rows(width: int, channels: int = 3) -> int:
    return max(1, _BAND // max(1, width * channels))


def latlong_from_imf(image: np.ndarray) -> np.ndarray:
    """An OpenEXR lat-long ``(H, W, C)`` resampled onto this project's pixel grid, **in place**
    when ``image`` is a writable float32 array (returned either way)."""
    a = np.asarray(image)
    if not (a.dtype == np.float32 and a.flags.writeable and a.flags.c_contiguous):
        a = np.array(a, dtype=np.float32)
    h, w = a.shape[:2]
    iy, wy = _from_imf_axis(h)
    ix, wx = _from_imf_axis(w)
    # out row y reads source rows iy[y] and iy[y] + 1 with y - 1 <= iy[y] <= y: top to bottom,
    # keeping the one source row that an output row has already replaced
    band = _band_rows(w, a.shape[2])
    kept = None  # source row y0 - 1, replaced by the previous band
    for y0 in range(0, h, band):
        y1 = min(h, y0 + band)
        lo = y0 - 1 if y0 > 0 else 0
        src = np.array(a[y0 : min(h, y1 + 1)])
        if y0 > 0:
            src = np.concatenate([kept[None], src])
        kept = src[(y1 - 1) - lo].copy()
        rows = _lerp(src, iy[y0:y1] - lo, wy[y0:y1], axis=0, i1=np.minimum(iy[y0:y1] + 1, h - 1) - lo)
        a[y0:y1] = _lerp(rows, ix, wx, axis=1)
    return a


def latlong_to_imf(latlong: np.ndarray) -> np.ndarray:
    """This project's lat-long ``(H, W, C)`` resampled onto OpenEXR's lat-long grid (a new array).

    Columns wrap across the seam; OpenEXR's first and last rows (the poles themselves) get the
    mean of our first and last rows.
    """
    a = np.asarray(latlong, dtype=np.float32)
    h, w = a.shape[:2]
    out = np.empty_like(a)
    band = _band_rows(w, a.shape[2])
    y = 0
    for rows in latlong_bands_to_imf((a[r : r + band] for r in range(0, h, band)), h, w):
        out[y : y + len(rows)] = rows
        y += len(rows)
    return out


def latlong_bands_to_imf(bands, height: int, width: int | None = None):
    """:func:`latlong_to_imf` of a lat-long given as row bands from the top (``(k, W, C)`` arrays
    adding up to ``height`` rows), yielded as OpenEXR's rows in bands: a large output streams to
    its file in the memory of a few bands (each OpenEXR row needs two of ours)."""
    h = int(height)
    w = 2 * h if width is None else int(width)
    cx = _fraction(np.arange(w), w) * w - 0.5  # in [-0.5, W - 0.5]: wraps across the seam
    fx = np.floor(cx)
    ix0, ix1, wx = np.mod(fx, w).astype(np.int64), np.mod(fx + 1, w).astype(np.int64), cx - fx
    iy, wy = _taps(_fraction(np.arange(h), h) * h - 0.5, h - 1)
    i1 = np.minimum(iy + 1, h - 1)
    need = i1.copy()  # the last of our rows each OpenEXR row needs (non-decreasing)
    need[0], need[-1] = 0, h - 1
    buf, base, have, y, top = None, 0, 0, 0, None
    for band in bands:
        band = np.asarray(band, dtype=np.float32)
        buf = band if buf is None else np.concatenate([buf, band])
        have += len(band)
        if top is None and len(buf):
            top = buf[0].mean(axis=0, dtype=np.float64)  # OpenEXR's first row: the zenith itself
        y1 = int(np.searchsorted(need, have - 1, side="right"))
        if y1 <= y:
            continue
        # (only row 0, the zenith set below, may name a row not read yet: clipped)
        rows = _lerp(buf, iy[y:y1] - base, wy[y:y1], axis=0, i1=np.minimum(i1[y:y1] - base, len(buf) - 1))
        out = _lerp(rows, ix0, wx, axis=1, i1=ix1)
        if h > 1 and y == 0:
            out[0] = top
        if h > 1 and y1 == h:
            out[-1] = buf[h - 1 - base].mean(axis=0, dtype=np.float64)  # the nadir
        yield out
        y = y1
        if y < h:
            drop = int(iy[y]) - base
            buf, base = buf[drop:], base + drop
    if y != h:
        raise ValueError(f"the bands hold {have} rows, not {h}")


def _strip_tiles():
    (_, _), tiles = L.CUBE_FILE_LAYOUTS["strip"]
    return tiles


def strip_from_imf(strip: np.ndarray) -> np.ndarray:
    """An OpenEXR cube envmap ``(6N, N, C)`` resampled onto the texel centres of the ``strip``
    layout, face by face, **in place** when ``strip`` is a writable float32 array."""
    a = np.asarray(strip)
    if not (a.dtype == np.float32 and a.flags.writeable and a.flags.c_contiguous):
        a = np.array(a, dtype=np.float32)
    n = a.shape[1]
    i, wgt = _from_imf_axis(n)
    for f in range(6):
        tile = a[f * n : (f + 1) * n]
        tile[:] = _lerp(_lerp(tile, i, wgt, axis=0), i, wgt, axis=1)
    return a


def strip_to_imf(strip: np.ndarray) -> np.ndarray:
    """A ``strip``-layout cube ``(6N, N, C)`` (texel centres) resampled onto OpenEXR's cube grid.

    OpenEXR's face pixels reach the cube's edges, half a texel beyond our outermost texel
    centres: each face is padded with the nearest texels of its neighbours first, so the edge
    pixels blend the two faces that meet there.
    """
    a = np.asarray(strip, dtype=np.float32)
    n = a.shape[1]
    out = np.empty_like(a)
    y, x = strip_ring_positions(n)
    band = _band_rows(n, a.shape[2])
    r = 0
    for rows in strip_bands_to_imf((a[k : k + band] for k in range(0, 6 * n, band)), n, a[y, x]):
        out[r : r + len(rows)] = rows
        r += len(rows)
    return out


def _ring(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the one-texel ring around an ``N × N`` tile padded to ``(N + 2)²``,
    in row-major order."""
    ring = np.zeros((n + 2, n + 2), dtype=bool)
    ring[0, :] = ring[-1, :] = ring[:, 0] = ring[:, -1] = True
    return np.nonzero(ring)


def strip_ring_positions(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Where :func:`strip_to_imf` pads each face from: the strip pixels ``(y, x)`` (each
    ``(6, 4(N + 1))`` int64, rows of the ``(6N, N)`` strip and columns) nearest to the ring of
    texel centres around face ``f``'s tile, in the row-major order of the padded tile's ring —
    so a streamed output fetches just these pixels (``conv.file_pixels(y, x)``)."""
    n = int(size)
    k = np.arange(-1, n + 1)
    s = 2.0 * (k + 0.5) / n - 1.0  # texel-centre coordinates of the padded tile
    rr, cc = _ring(n)
    ys, xs = [], []
    for _, _, fwd, right, up in _strip_tiles():  # (tile rows 0-5 in order)
        ax = {q: np.array(L._AX[q], dtype=np.float64) for q in (fwd, right, up)}
        d = ax[fwd] + s[cc][:, None] * ax[right] - s[rr][:, None] * ax[up]
        face, col, row = _strip_position(d, n, "texel")
        xs.append(np.clip(np.rint(col), 0, n - 1).astype(np.int64))
        ys.append(face * n + np.clip(np.rint(row), 0, n - 1).astype(np.int64))
    return np.stack(ys), np.stack(xs)


def strip_bands_to_imf(bands, size: int, ring):
    """:func:`strip_to_imf` of a strip given as row bands from the top (``(k, N, C)`` arrays
    adding up to ``6N`` rows) and its faces' rings (``ring``: ``(6, 4(N + 1), C)``, the strip's
    pixels at :func:`strip_ring_positions`), yielded as OpenEXR's strip rows in bands: each
    face's padded tile is resampled along its rows as its rows arrive (an output row needs two
    padded rows), so a large cube streams to its file in the memory of a few bands (of at most
    ~8 MB: larger ones are taken in parts)."""
    n = int(size)
    ring = np.asarray(ring, dtype=np.float32)
    rr, cc = _ring(n)
    inner = (rr > 0) & (rr < n + 1)
    c = _fraction(np.arange(n), n) * n - 0.5 + 1.0  # OpenEXR positions in padded texel units
    i, wgt = _taps(c, n + 1)
    need = i + 1  # the last padded row each output row needs (non-decreasing, <= n + 1)
    step = _band_rows(n + 2, ring.shape[-1] if ring.ndim == 3 else 1)

    def face_rows(f, buf, base, have, y):
        """Output rows of face ``f`` whose padded rows are in ``buf`` (padded rows ``base`` …)."""
        y1 = int(np.searchsorted(need, have - 1, side="right"))
        if y1 <= y:
            return None, buf, base, y
        rows = _lerp(buf, i[y:y1] - base, wgt[y:y1], axis=0, i1=i[y:y1] + 1 - base)
        out = _lerp(rows, i, wgt, axis=1)
        if y1 < n:
            drop = int(i[y1]) - base
            buf, base = buf[drop:], base + drop
        return out, buf, base, y1

    bands = iter(bands)
    pending = None  # rows of the current input band not used yet
    for f in range(6):
        edge = ring[f]
        left, right = edge[inner & (cc == 0)], edge[inner & (cc == n + 1)]
        buf, base, have, y = edge[rr == 0][None], 0, 1, 0  # padded row 0: the ring's top
        got = 0  # interior rows of face f read
        while got < n:
            if pending is None or not len(pending):
                try:
                    pending = np.asarray(next(bands), dtype=np.float32)
                except StopIteration:
                    raise ValueError(f"the bands hold {f * n + got} rows, not {6 * n}") from None
                continue
            take = pending[: min(n - got, step)]  # (a large band in parts: fewer temporaries)
            pending = pending[len(take) :]
            pad = np.empty((len(take), n + 2) + ring.shape[2:], dtype=np.float32)
            pad[:, 1:-1] = take
            pad[:, 0], pad[:, -1] = left[got : got + len(take)], right[got : got + len(take)]
            buf = np.concatenate([buf, pad])
            got += len(take)
            have += len(take)
            out, buf, base, y = face_rows(f, buf, base, have, y)
            if out is not None:
                yield out
        buf = np.concatenate([buf, edge[rr == n + 1][None]])  # padded row N + 1: the ring's bottom
        out, buf, base, y = face_rows(f, buf, base, have + 1, y)
        if out is not None:
            yield out
    rest = 0 if pending is None else len(pending)
    for extra in bands:
        rest += len(extra)
    if rest:
        raise ValueError(f"the bands hold {6 * n + rest} rows, not {6 * n}")


# ---------------------------------------------------------------------------------------------
# Straight from one OpenEXR envmap to another (no detour through this project's grids)
# ---------------------------------------------------------------------------------------------

#: The two OpenEXR envmap types and the layout names of their images here.
ENVMAP_LAYOUTS = {"latlong": "latlong", "cube": "strip"}


def _imf_size(shape, envmap: str) -> int:
    return int(shape[0]) if envmap == "latlong" else int(shape[1])


def _pixel_angle(envmap: str, size: int) -> float:
    return float(np.sqrt(4.0 * np.pi / ((2 if envmap == "latlong" else 6) * size * size)))


def _positions_to_directions(envmap: str, size: int, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directions (our frame) of continuous OpenEXR pixel positions and the solid angle per
    unit pixel area there (up to a constant): the weights of a footprint average."""
    n = size
    if envmap == "latlong":
        h, w = n, 2 * n
        lat = np.pi * (0.5 - _fraction(np.clip(y, 0, h - 1), h))
        lon = 2.0 * np.pi * (0.5 - _fraction(x, w))
        e = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat) * np.ones_like(lon), np.cos(lon) * np.cos(lat)], -1)
        return e * _FLIP, np.cos(lat)
    face = np.clip(np.floor((y + 0.5) / n), 0, 5).astype(np.int64)
    col, row = x, y - face * n
    d = np.empty(np.shape(x) + (3,))
    jac = np.empty(np.shape(x))
    for f, (axis, sign, ax_x, ax_y, col_from, col_flip, row_from, row_flip) in enumerate(_IMF_FACES):
        m = face == f
        c = (n - 1) - col[m] if col_flip else col[m]
        r = (n - 1) - row[m] if row_flip else row[m]
        p = {col_from: c, row_from: r}
        e = np.zeros((int(m.sum()), 3))
        e[:, axis] = sign
        e[:, ax_x] = 2.0 * p["x"] / (n - 1) - 1.0 if n > 1 else 0.0
        e[:, ax_y] = 2.0 * p["y"] / (n - 1) - 1.0 if n > 1 else 0.0
        r2 = (e * e).sum(-1)
        d[m] = e / np.sqrt(r2)[:, None] * _FLIP
        jac[m] = r2**-1.5
    return d, jac


def sample_envmap(image: np.ndarray, envmap: str, directions) -> np.ndarray:
    """Bilinear radiance of an OpenEXR envmap (as stored) along directions ``(..., 3)``.

    OpenEXR's grids need no padding: lat-long pixels reach the poles and both sides of the seam,
    cube-face pixels reach the face edges, so every direction falls between four pixels of one
    row pair or one face.
    """
    a = np.asarray(image, dtype=np.float32)
    d = np.asarray(directions, dtype=np.float64)
    if envmap == "latlong":
        h, w = a.shape[:2]
        x, y = direction_to_latlong(d, h, w)
        base = np.zeros(x.shape, dtype=np.int64)
        last_x, last_y = w - 1, h - 1
    else:
        n = a.shape[1]
        face, x, y = _strip_position(d, n, "imf")
        base = face * n
        last_x = last_y = n - 1
    x0 = np.clip(np.floor(x), 0, max(last_x - 1, 0)).astype(np.int64)
    y0 = np.clip(np.floor(y), 0, max(last_y - 1, 0)).astype(np.int64)
    x1, y1 = np.minimum(x0 + 1, last_x), np.minimum(y0 + 1, last_y)
    fx = np.clip(x - x0, 0.0, 1.0).astype(np.float32)[..., None]
    fy = np.clip(y - y0, 0.0, 1.0).astype(np.float32)[..., None]
    top = a[base + y0, x0] * (1 - fx) + a[base + y0, x1] * fx
    bottom = a[base + y1, x0] * (1 - fx) + a[base + y1, x1] * fx
    return top * (1 - fy) + bottom * fy


#: The OpenEXR envmap type each layout is stored as.
ENVMAP_OF = {"latlong": "latlong", "strip": "cube"}


def direct_envmap_size(shape, envmap: str | None, to: str, size: int | None, rotation, output) -> int | None:
    """The size of the OpenEXR envmap an envmap image of ``shape`` (type ``envmap``) is converted
    to straight on OpenEXR's grids (:func:`convert_envmap`, ``to`` ``"latlong"`` or ``"strip"``,
    ``output`` an ``.exr``), skipping the two resamplings of a detour through this project's grid;
    None when that is not the case, when it is rotated or when the source is over 4× finer than
    the output (:func:`~relightviewer.probe.convert.convert_probe` then filters it properly)."""
    if envmap not in ("latlong", "cube") or output is None or str(output)[-4:].lower() != ".exr":
        return None
    if to not in ENVMAP_OF or (rotation is not None and any(rotation)):
        return None
    dst = ENVMAP_OF[to]
    n_src = _imf_size(shape, envmap)
    n = int(size) if size is not None else default_size(envmap, dst, n_src)
    return None if resolution_ratio(envmap, n_src, dst, n) > 4.0 else n


def default_size(src: str, dst: str, n_src: int) -> int:
    """The output size that keeps the source's resolution (lat-long height H ↔ cube face H/2)."""
    if (src, dst) == ("latlong", "cube"):
        return max(1, round(n_src / 2))
    return 2 * n_src if (src, dst) == ("cube", "latlong") else n_src


def resolution_ratio(src: str, n_src: int, dst: str, n_dst: int) -> float:
    """Output pixel angle over source pixel angle (> 1: downsampling)."""
    return _pixel_angle(dst, n_dst) / _pixel_angle(src, n_src)


def convert_envmap(image: np.ndarray, src: str, dst: str, size: int | None = None, *,
                   supersample: int | None = None, chunk: int = 1 << 20) -> np.ndarray:
    """Convert an OpenEXR envmap (``src`` ``"latlong"`` or ``"cube"``, pixels as stored) into
    another one on OpenEXR's grid, sampling the source where ImfEnvmap puts its pixels.

    Every output pixel is the solid-angle-weighted mean of ``s × s`` bilinear look-ups over its
    footprint (``s`` from the resolution ratio as in :func:`relightviewer.probe.convert.convert_probe`:
    1 when clearly upsampling, 2–8 otherwise).  Meant for sources at most ~4× finer than the
    output (no area pre-reduction or peak splatting: :func:`~relightviewer.probe.convert.convert_probe`
    on this project's grid does those).  Returns ``(H, 2H, C)`` or ``(6N, N, C)`` float32 (the
    same envmap at the same size: a copy).
    """
    a = np.asarray(image, dtype=np.float32)
    n_src = _imf_size(a.shape, src)
    n = int(size) if size is not None else default_size(src, dst, n_src)
    if src == dst and n == n_src:
        return a.copy()
    shape = (n, 2 * n) if dst == "latlong" else (6 * n, n)
    out = np.empty(shape + a.shape[2:], dtype=np.float32)
    r0 = 0
    for band in convert_envmap_bands(a, src, dst, n, supersample=supersample, chunk=chunk):
        out[r0 : r0 + len(band)] = band
        r0 += len(band)
    return out


def convert_envmap_bands(image: np.ndarray, src: str, dst: str, size: int, *, rows: int | None = None,
                         supersample: int | None = None, chunk: int = 1 << 20):
    """:func:`convert_envmap`'s output from the top, ``rows`` rows a band (default ~16 MB of
    float32 RGB), each ``(k, W, C)`` float32: the same pixels bit for bit (every pixel is summed
    on its own), so that a large envmap → envmap conversion is written without being held (#17).
    The same envmap at the same size yields the image's own rows (no copy)."""
    a = np.asarray(image, dtype=np.float32)
    n = int(size)
    n_src = _imf_size(a.shape, src)
    height, width = (n, 2 * n) if dst == "latlong" else (6 * n, n)
    rows = max(1, int(rows) if rows is not None else (4 << 20) // (3 * width))
    if src == dst and n == n_src:
        yield from (a[y0 : y0 + rows] for y0 in range(0, height, rows))
        return
    ratio = resolution_ratio(src, n_src, dst, n)
    s = int(supersample) if supersample else (1 if ratio < 0.7 else min(max(2, int(np.ceil(2.0 * ratio))), 8))
    step = max(1024, chunk // (s * s))
    offsets = (np.arange(s) + 0.5) / s - 0.5
    for y0 in range(0, height, rows):
        y1 = min(height, y0 + rows)
        band = np.empty(((y1 - y0) * width,) + a.shape[2:], dtype=np.float32)
        first, total = y0 * width, (y1 - y0) * width
        for k0 in range(0, total, step):
            rr, cc = np.divmod(np.arange(first + k0, first + min(total, k0 + step)), width)
            acc = np.zeros((rr.size,) + a.shape[2:], dtype=np.float64)
            wsum = np.zeros(rr.size)
            for oy in offsets:
                for ox in offsets:
                    d, wgt = _positions_to_directions(dst, n, cc + ox, rr + oy)
                    wgt = np.maximum(wgt, 1e-6)
                    acc += sample_envmap(a, src, d) * wgt[:, None]
                    wsum += wgt
            band[k0 : k0 + rr.size] = acc / wsum[:, None]
        yield band.reshape((y1 - y0, width) + a.shape[2:])
