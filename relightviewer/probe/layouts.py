"""Direction ↔ pixel mappings for the probe layouts (conventions of shared/DESIGN.md).

Right-handed, +Y up, the default view looks along −Z.  All functions are vectorised over
arrays of directions ``(..., 3)`` (unit vectors, float64 unless stated) or pixel coordinates.

Lat-long (equirectangular), ``W = 2H``: pixel centre ``u = (x + 0.5)/W``, ``v = (y + 0.5)/H``,
``θ = π v`` (0 at the zenith), ``φ = 2π (u − 0.5)``, ``d = (sin θ sin φ, cos θ, −sin θ cos φ)``.
The image centre is −Z on the horizon and ``u = 0.75`` is +X.

Cube maps are ``(6, N, N, 3)`` in OpenGL face order +X, −X, +Y, −Y, +Z, −Z; each face is laid
out exactly as ``ctx.texture_cube`` expects (row 0 of the array is t = 0, the GL spec's
sc/tc/ma table), so the array uploads unchanged.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "layout_pixels",
    "latlong_directions",
    "latlong_solid_angles",
    "direction_to_latlong",
    "CUBE_FACES",
    "cube_directions",
    "cube_solid_angles",
    "cube_face_solid_angles",
    "direction_to_cube",
    "cube_face_basis",
]


def latlong_directions(height: int, width: int | None = None) -> np.ndarray:
    """Unit directions of the pixel centres of a lat-long map: ``(H, W, 3) float64``."""
    width = 2 * height if width is None else width
    theta = np.pi * (np.arange(height) + 0.5) / height
    phi = 2.0 * np.pi * ((np.arange(width) + 0.5) / width - 0.5)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    sp, cp = np.sin(phi)[None, :], np.cos(phi)[None, :]
    d = np.empty((height, width, 3))
    d[..., 0] = st * sp
    d[..., 1] = np.broadcast_to(ct, (height, width))
    d[..., 2] = -st * cp
    return d


def latlong_solid_angles(height: int, width: int | None = None) -> np.ndarray:
    """Exact solid angle of every lat-long pixel, ``(H, W) float64``; sums to 4π.

    ``(2π/W) (cos θ₀ − cos θ₁)`` over the pixel's latitude band (the ``sin θ`` midpoint rule of
    DESIGN.md is its first-order approximation).
    """
    width = 2 * height if width is None else width
    edges = np.cos(np.pi * np.arange(height + 1) / height)
    band = (edges[:-1] - edges[1:]) * (2.0 * np.pi / width)
    return np.broadcast_to(band[:, None], (height, width)).copy()


def direction_to_latlong(d: np.ndarray, height: int, width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Continuous pixel coordinates ``(x, y)`` of directions ``(..., 3)`` in a lat-long map.

    Pixel centres are at integer + 0.5 (``x = u W``, ``y = v H``).
    """
    width = 2 * height if width is None else width
    d = np.asarray(d, dtype=np.float64)
    # atan2 needs no normalisation and is accurate near the poles (arccos is not)
    theta = np.arctan2(np.hypot(d[..., 0], d[..., 2]), d[..., 1])
    phi = np.arctan2(d[..., 0], -d[..., 2])
    u = phi / (2.0 * np.pi) + 0.5
    v = theta / np.pi
    return u * width, v * height


#: OpenGL cube face order.
CUBE_FACES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")

# GL spec table (OpenGL 4.5 §8.13): for each face, major axis ma and the directions of the
# texture coordinates sc and tc:  s = (sc/|ma| + 1)/2,  t = (tc/|ma| + 1)/2.
# Rows: (major axis vector, vector along +sc, vector along +tc).
_FACE_BASIS = np.array(
    [
        [[1, 0, 0], [0, 0, -1], [0, -1, 0]],  # +X: sc = -z, tc = -y
        [[-1, 0, 0], [0, 0, 1], [0, -1, 0]],  # -X: sc = +z, tc = -y
        [[0, 1, 0], [1, 0, 0], [0, 0, 1]],  # +Y: sc = +x, tc = +z
        [[0, -1, 0], [1, 0, 0], [0, 0, -1]],  # -Y: sc = +x, tc = -z
        [[0, 0, 1], [1, 0, 0], [0, -1, 0]],  # +Z: sc = +x, tc = -y
        [[0, 0, -1], [-1, 0, 0], [0, -1, 0]],  # -Z: sc = -x, tc = -y
    ],
    dtype=np.float64,
)


def cube_face_basis() -> np.ndarray:
    """``(6, 3, 3)``: per face the major axis, the +s direction and the +t direction."""
    return _FACE_BASIS.copy()


def cube_directions(size: int) -> np.ndarray:
    """Unit directions of every cube-map texel centre: ``(6, N, N, 3) float64``.

    Array index ``[face, row, col]`` is texel ``(s, t) = ((col + 0.5)/N, (row + 0.5)/N)``.
    """
    c = 2.0 * (np.arange(size) + 0.5) / size - 1.0
    sc = c[None, None, :]  # varies along columns
    tc = c[None, :, None]  # varies along rows
    ma, s_axis, t_axis = _FACE_BASIS[:, 0], _FACE_BASIS[:, 1], _FACE_BASIS[:, 2]
    d = ma[:, None, None, :] + sc[..., None] * s_axis[:, None, None, :] + tc[..., None] * t_axis[:, None, None, :]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def cube_solid_angles(size: int) -> np.ndarray:
    """Exact solid angle of every cube texel, ``(6, N, N) float64``; sums to 4π.

    Uses the closed form of the solid angle subtended by the rectangle from the face centre to
    ``(x, y)`` on the unit-distance plane: ``atan2(x y, sqrt(x² + y² + 1))``.
    """
    return np.broadcast_to(cube_face_solid_angles(size), (6, size, size)).copy()


def cube_face_solid_angles(size: int) -> np.ndarray:
    """The texel solid angles of one face, ``(N, N) float64`` (every face has the same):
    :func:`cube_solid_angles` without its six copies (805 MB for N = 4096)."""
    e = 2.0 * np.arange(size + 1) / size - 1.0
    x, y = e[None, :], e[:, None]
    f = np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))
    return f[1:, 1:] - f[:-1, 1:] - f[1:, :-1] + f[:-1, :-1]


def direction_to_cube(d: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face index and continuous texel coordinates ``(face, col, row)`` of directions ``(..., 3)``.

    ``col = s N`` and ``row = t N`` with texel centres at integer + 0.5.
    """
    d = np.asarray(d, dtype=np.float64)
    ax = np.abs(d)
    major = np.argmax(ax, axis=-1)
    sign_neg = np.take_along_axis(d, major[..., None], axis=-1)[..., 0] < 0
    face = 2 * major + sign_neg
    basis = _FACE_BASIS[face]  # (..., 3, 3)
    ma = np.einsum("...k,...k->...", d, basis[..., 0, :])
    sc = np.einsum("...k,...k->...", d, basis[..., 1, :]) / ma
    tc = np.einsum("...k,...k->...", d, basis[..., 2, :]) / ma
    return face, (sc + 1.0) * 0.5 * size, (tc + 1.0) * 0.5 * size


# ---------------------------------------------------------------------------------------------
# Angular map and mirror ball (square images, a disk inscribed in the square).
#
# Normalised coordinates of pixel centres: ``a = 2 (x + 0.5)/N − 1`` (right), ``b = 1 − 2 (y + 0.5)/N``
# (up), ``r = √(a² + b²) ≤ 1``.
# ---------------------------------------------------------------------------------------------

#: Layouts stored as one square image with the sphere mapped onto the inscribed disk.
DISK_LAYOUTS = ("angular", "mirrorball")


def disk_coordinates(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised coordinates ``(a, b)`` of the pixel centres of an ``N × N`` disk image.

    Returns two ``(N, N) float64`` arrays; ``a`` grows to the right, ``b`` upwards.
    """
    c = 2.0 * (np.arange(size) + 0.5) / size - 1.0
    return np.broadcast_to(c[None, :], (size, size)).copy(), np.broadcast_to(-c[:, None], (size, size)).copy()


def _disk_ab_to_direction(layout: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    r2 = a * a + b * b
    r = np.sqrt(r2)
    d = np.empty(np.shape(a) + (3,))
    if layout == "angular":
        alpha = np.pi * np.minimum(r, 1.0)
        # sin(π r)/r → π at the centre.
        s = np.where(r > 1e-12, np.sin(alpha) / np.maximum(r, 1e-300), np.pi)
        d[..., 0] = a * s
        d[..., 1] = b * s
        d[..., 2] = -np.cos(alpha)
    elif layout == "mirrorball":
        nz = np.sqrt(np.maximum(1.0 - r2, 0.0))
        # reflect((0, 0, −1), n) with n = (a, b, nz).
        d[..., 0] = 2.0 * nz * a
        d[..., 1] = 2.0 * nz * b
        d[..., 2] = 2.0 * nz * nz - 1.0
        # outside the disk the formula is meaningless; keep the rim direction −Z.
        d[r2 > 1.0] = (0.0, 0.0, -1.0)
    else:
        raise ValueError(f"unknown disk layout {layout!r}; use one of {DISK_LAYOUTS}")
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)


def disk_directions(layout: str, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Directions of the pixel centres of an angular map or mirror ball image.

    Parameters
    ----------
    layout : {"angular", "mirrorball"}
    size : int
        Image side ``N``.

    Returns
    -------
    directions : (N, N, 3) float64
        Unit directions (``−Z`` is written outside the disk).
    inside : (N, N) bool
        Pixel centre inside the disk (``r ≤ 1``).
    """
    a, b = disk_coordinates(size)
    return _disk_ab_to_direction(layout, a, b), (a * a + b * b) <= 1.0


def disk_jacobian(layout: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solid angle per unit area of the normalised ``(a, b)`` plane, ``dΩ / (da db)``; 0 outside.

    Angular map: ``π sin(π r) / r`` (α = π r); mirror ball: the constant 4 (α = 2 arcsin r, so
    ``sin α dα = 4 r dr``).  Both integrate to 4π over the unit disk.
    """
    r2 = a * a + b * b
    r = np.sqrt(r2)
    inside = r2 <= 1.0
    if layout == "angular":
        j = np.where(r > 1e-12, np.pi * np.sin(np.pi * np.minimum(r, 1.0)) / np.maximum(r, 1e-300), np.pi * np.pi)
    elif layout == "mirrorball":
        j = np.full(np.shape(r), 4.0)
    else:
        raise ValueError(f"unknown disk layout {layout!r}; use one of {DISK_LAYOUTS}")
    return np.where(inside, j, 0.0)


def disk_solid_angles(layout: str, size: int, subsamples: int = 8) -> np.ndarray:
    """Solid angle of every pixel of an angular map / mirror ball, ``(N, N) float64``.

    Integrates :func:`disk_jacobian` over each pixel with ``subsamples × subsamples`` Gauss–Legendre
    points (pixels cut by the rim get their partial share); the angular map's Jacobian vanishes
    at the rim, so the total is 4π to ~1e-7.  The mirror ball's Jacobian is constant, so its
    solid angles are 4 × the exact area of pixel ∩ disk (closed form) and sum to 4π exactly.
    """
    if layout == "mirrorball":
        return 4.0 * _pixel_disk_areas(size)
    g, w = np.polynomial.legendre.leggauss(subsamples)
    h = 2.0 / size
    c = -1.0 + h * (np.arange(size) + 0.5)
    off = 0.5 * h * g
    ww = 0.5 * w
    # The Jacobian depends on r only: the map is symmetric under a -> -a, b -> -b and a <-> b, so
    # one quadrant is integrated (in tiles of about 2^20 points: peak memory O(N²) for the result,
    # not O(N² s²) temporaries) and mirrored.
    half = (size + 1) // 2
    q = np.zeros((half, half))
    a = (c[size - half :, None] + off[None, :]).reshape(-1)  # the right half's a samples, (half*s,)
    rows = max(1, (1 << 20) // max(1, a.size * subsamples))
    for r0 in range(0, half, rows):
        r1 = min(half, r0 + rows)
        for i in range(subsamples):
            b_vals = c[size - half + r0 : size - half + r1] + off[i]  # one b per pixel row (b >= 0 half)
            j = disk_jacobian(layout, a[None, :], b_vals[:, None])  # (rows, half*s)
            q[r0:r1] += ww[i] * (j.reshape(r1 - r0, half, subsamples) @ ww)
    k = np.arange(size)
    idx = np.where(k >= size - half, k, size - 1 - k) - (size - half)  # each pixel's mirror in the quadrant
    total = q[np.ix_(idx, idx)]
    return total * h * h


def _quadrant_disk_area(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Signed area of ``{0 ≤ u ≤ x, 0 ≤ v ≤ y, u² + v² ≤ 1}`` (odd in x and in y)."""
    sx, sy = np.sign(x), np.sign(y)
    x, y = np.minimum(np.abs(x), 1.0), np.minimum(np.abs(y), 1.0)
    ustar = np.sqrt(np.maximum(1.0 - y * y, 0.0))
    m = np.minimum(x, ustar)

    def g(u):
        return 0.5 * (u * np.sqrt(np.maximum(1.0 - u * u, 0.0)) + np.arcsin(u))

    return sx * sy * (y * m + g(x) - g(m))


def _pixel_disk_areas(size: int) -> np.ndarray:
    """Exact area of every pixel ∩ unit disk in normalised units, ``(N, N) float64``."""
    e = 2.0 * np.arange(size + 1) / size - 1.0
    f = _quadrant_disk_area(e[None, :], e[:, None])
    return np.abs(f[1:, 1:] - f[:-1, 1:] - f[1:, :-1] + f[:-1, :-1])


def direction_to_disk(layout: str, d: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Continuous pixel coordinates ``(x, y)`` of directions ``(..., 3)`` in a disk image.

    Pixel centres are at integer + 0.5.  Angular: ``r = arccos(−d_z)/π``; mirror ball:
    ``r = sin(arccos(d_z)/2) = √((1 − d_z)/2)``; the azimuth is that of ``(d_x, d_y)``.
    """
    d = np.asarray(d, dtype=np.float64)
    n = np.maximum(np.linalg.norm(d, axis=-1), 1e-300)
    dx, dy, dz = d[..., 0] / n, d[..., 1] / n, d[..., 2] / n
    if layout == "angular":
        r = np.arccos(np.clip(-dz, -1.0, 1.0)) / np.pi
    elif layout == "mirrorball":
        r = np.sqrt(np.clip((1.0 - dz) * 0.5, 0.0, 1.0))
    else:
        raise ValueError(f"unknown disk layout {layout!r}; use one of {DISK_LAYOUTS}")
    rho = np.hypot(dx, dy)
    safe = rho > 1e-15
    ca = np.where(safe, dx / np.where(safe, rho, 1.0), 0.0)
    sa = np.where(safe, dy / np.where(safe, rho, 1.0), 0.0)
    a, b = r * ca, r * sa
    return (a + 1.0) * 0.5 * size, (1.0 - b) * 0.5 * size


# ---------------------------------------------------------------------------------------------
# File layouts of cube maps: crosses, the OpenEXR strip and six separate faces.
#
# Each tile of a file layout shows one cube face as seen from inside the cube: tile pixel
# (i, j) looks along ``F + sx R + sy U`` with ``sx = 2 (j + 0.5)/N − 1`` and
# ``sy = 1 − 2 (i + 0.5)/N`` (F forward = the face's axis, R right, U up).
# ---------------------------------------------------------------------------------------------

_AX = {
    "+X": (1, 0, 0), "-X": (-1, 0, 0), "+Y": (0, 1, 0), "-Y": (0, -1, 0), "+Z": (0, 0, 1), "-Z": (0, 0, -1),
}  # fmt: skip

#: Tile placements ``(tile_row, tile_col, forward, right, up)`` of every cube file layout, and
#: the layout's size in tiles ``(rows, cols)``.
#:
#: - ``cross-h``: horizontal cross, 4 × 3 tiles: −X, −Z, +X, +Z in the middle row (−Z, the default
#:   view, in the second column), +Y above and −Y below −Z.
#: - ``cross-v``: vertical cross (HDR Shop), 3 × 4 tiles: +Y, −Z, −Y, +Z down the middle column,
#:   −X and +X beside −Z; the +Z tile at the bottom is upside down, continuing from −Y.
#: - ``strip``: OpenEXR's cube envmap (``Imf::CubeMap``), faces stacked vertically in OpenEXR's
#:   order +X, −X, +Y, −Y, +Z, −Z of *its* frame, whose lat-long centre is +Z; its frame is ours
#:   turned 180° about +Y (``(x, y, z)_exr = (−x, y, −z)``), so its first tile looks along our −X.
#:   OpenEXR places pixel centres on the face edges (a ``(N − 1)`` scale); here they are at
#:   texel centres like every other cube layout, and files tagged ``envmap`` are resampled
#:   between the two as they are read and written (:mod:`relightviewer.probe.imf_envmap`).
CUBE_FILE_LAYOUTS = {
    "cross-h": (
        (3, 4),
        (
            (1, 0, "-X", "-Z", "+Y"),
            (1, 1, "-Z", "+X", "+Y"),
            (1, 2, "+X", "+Z", "+Y"),
            (1, 3, "+Z", "-X", "+Y"),
            (0, 1, "+Y", "+X", "+Z"),
            (2, 1, "-Y", "+X", "-Z"),
        ),
    ),
    "cross-v": (
        (4, 3),
        (
            (0, 1, "+Y", "+X", "+Z"),
            (1, 0, "-X", "-Z", "+Y"),
            (1, 1, "-Z", "+X", "+Y"),
            (1, 2, "+X", "+Z", "+Y"),
            (2, 1, "-Y", "+X", "-Z"),
            (3, 1, "+Z", "+X", "-Y"),
        ),
    ),
    "strip": (
        (6, 1),
        (
            (0, 0, "-X", "-Z", "+Y"),
            (1, 0, "+X", "+Z", "+Y"),
            (2, 0, "+Y", "-X", "-Z"),
            (3, 0, "-Y", "-X", "+Z"),
            (4, 0, "-Z", "+X", "+Y"),
            (5, 0, "+Z", "-X", "+Y"),
        ),
    ),
}

#: File-name suffixes of the six separate face files, in GL face order.
FACE_FILE_SUFFIXES = ("px", "nx", "py", "ny", "pz", "nz")


def layout_pixels(layout: str, size: int) -> int:
    """Pixels of a probe of ``size`` in ``layout`` (lat-long height, face side or disk side): what
    a ``--size`` asks for, checked against the memory budget before anything is allocated."""
    n = int(size)
    if layout == "latlong":
        return 2 * n * n
    if layout in DISK_LAYOUTS:
        return n * n
    if layout in CUBE_FILE_LAYOUTS:
        (rows, cols), _ = CUBE_FILE_LAYOUTS[layout]
        return rows * cols * n * n
    if layout in ("cube", "faces"):
        return 6 * n * n
    raise ValueError(f"unknown layout {layout!r}")


def tile_index_maps(forward: str, right: str, up: str, size: int) -> tuple[int, np.ndarray, np.ndarray]:
    """Which GL cube texel each pixel of a tile shows.

    Returns ``(face, rows, cols)`` with ``rows, cols : (N, N) int`` so that
    ``tile = cube[face][rows, cols]`` exactly (cube faces and tiles share texel centres, so the
    rearrangement is a lossless permutation).
    """
    face = CUBE_FACES.index(forward)
    f = np.array(_AX[forward], dtype=np.float64)
    if not np.allclose(_FACE_BASIS[face, 0], f):
        raise AssertionError("face table mismatch")
    r_ax, u_ax = np.array(_AX[right], float), np.array(_AX[up], float)
    s_ax, t_ax = _FACE_BASIS[face, 1], _FACE_BASIS[face, 2]
    # (sc, tc) = M (sx, sy); M is a signed permutation.
    m = np.array([[r_ax @ s_ax, u_ax @ s_ax], [r_ax @ t_ax, u_ax @ t_ax]])
    i, j = np.mgrid[0:size, 0:size]
    sx_idx = j
    sy_idx = size - 1 - i

    def pick(row):
        k = int(np.flatnonzero(row)[0])
        idx = sx_idx if k == 0 else sy_idx
        return idx if row[k] > 0 else size - 1 - idx

    return face, pick(m[1]), pick(m[0])
