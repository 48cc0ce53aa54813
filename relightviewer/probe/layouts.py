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
    "latlong_directions",
    "latlong_solid_angles",
    "direction_to_latlong",
    "CUBE_FACES",
    "cube_directions",
    "cube_solid_angles",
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
    theta = np.arccos(np.clip(d[..., 1] / np.maximum(np.linalg.norm(d, axis=-1), 1e-300), -1.0, 1.0))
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
    e = 2.0 * np.arange(size + 1) / size - 1.0
    x, y = e[None, :], e[:, None]
    f = np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))
    a = f[1:, 1:] - f[:-1, 1:] - f[1:, :-1] + f[:-1, :-1]
    return np.broadcast_to(a, (6, size, size)).copy()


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
