"""Light probes in their own layout as weighted pixel samples: SH and exact irradiance straight
from the source pixels, without resampling to a lat-long first.

A lat-long probe has closed-form pixel integrals (:mod:`.sh`, :mod:`.exact`).  Every other
layout — angular map, mirror ball, cube (and its crosses, strip and face files, which are exact
texel permutations of the cube) — is read here as ``N`` pixel samples, each with

- its radiance ``L_i`` (the pixel value, float64 in the sums),
- its solid angle ``Ω_i`` (exact: closed form for the cube and the mirror ball, Gauss–Legendre
  quadrature of the disk Jacobian for the angular map; pixels cut by the disk's rim get their
  partial share, pixels outside it 0 and are skipped),
- its direction ``d_i`` and the length ratio ``μ_i = |∫ ω dω| / Ω_i`` of its first moment
  (``1 − μ`` is the pixel's angular spread): pixel centres and the second-order ratio
  ``1 − (e_r² + e_t²)/24`` of a rectangle of angular sides ``e_r × e_t`` inside; quadrature of
  the pixel's covered part (8 × 8 points) near the rim of a disk, where a mirror ball's pixels
  stretch over many degrees.

Then

- the SH projection is ``L_k = Σ_i L_i Y_k(d_i) Ω_i`` (:func:`source_sh_project`), one pass over
  the pixels in row blocks (memory O(block)); bands ≤ 2 of an even-sized source of 512² or more
  through the block fit below (blocks of up to 8 × 8 pixels, within ~1e-7 of the pixel sums);
- the exact method's source is a lat-long grid of :class:`~relightviewer.diffuse.exact.Patches`
  that *bins* the pixels (:func:`source_latlong_patches`): each pixel's power ``L Ω`` and first
  moment ``L Ω μ d`` go, whole, into the patch containing its direction, so every patch keeps the
  exact power and first moment of its pixels (a sun stays where it is) — the same reading the
  lat-long path makes of an area-downsampled source — and the lat-long machinery (the FFT path,
  the tiled direct sum, ``auto``'s coarse reference) runs unchanged;
- a coarse grid (``auto``'s 64-row reference of a large probe) bins ``k × k`` pixel blocks
  instead, each with the exact power and first moment of its pixels — away from a disk's rim
  summed through a quadratic fit of the pixel weights over the block (:func:`_smooth_blocks`:
  the radiance is read once, in two matrix products per band of rows, and the geometry is
  evaluated at six points per block instead of every pixel), within ~1e-8 of the pixel sums.

References
----------
P. Debevec, "Rendering Synthetic Objects into Real Scenes", SIGGRAPH 1998 (angular map, mirror
ball).  R. Ramamoorthi and P. Hanrahan, SIGGRAPH 2001 (SH projection).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from relightviewer.diffuse.exact import Patches, _finish_patches
from relightviewer.diffuse.sh import SH9_BASIS_CONSTANTS, _check_order, sh_basis
from relightviewer.errors import InputError
from relightviewer.probe.layouts import cube_face_basis, direction_to_latlong
from relightviewer.validate import check_int, check_probe

__all__ = [
    "SOURCE_LAYOUTS",
    "PixelSource",
    "pixel_source",
    "disk_row_solid_angles",
    "cube_face_solid_angles",
    "source_sh_project",
    "source_latlong_patches",
    "scan_source",
    "probe_sh_project",
]

#: Layouts read as pixel samples (``latlong`` has its own closed forms).
SOURCE_LAYOUTS = ("angular", "mirrorball", "cube", "faces", "cross-h", "cross-v", "strip")
_DISKS = ("angular", "mirrorball")
_CUBE_FILES = ("cross-h", "cross-v", "strip")

# Gauss–Legendre points for fully covered disk pixels (the Jacobian is analytic there) and for
# pixels near / on the rim (covered part only).
_INNER_GL = 2
_RIM_GL = 8


@lru_cache(maxsize=8)
def _leggauss01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes in ``[−½, ½]`` and weights summing to 1."""
    g, w = np.polynomial.legendre.leggauss(n)
    g, w = 0.5 * g, 0.5 * w
    g.flags.writeable = w.flags.writeable = False  # cached
    return g, w


def _disk_alpha(layout: str, r: np.ndarray) -> np.ndarray:
    """Angle ``α`` from the layout's centre direction at normalised radius ``r ≤ 1``."""
    if layout == "angular":
        return np.pi * r
    return 2.0 * np.arcsin(np.minimum(r, 1.0))


def _disk_dirs(layout: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unit directions at disk coordinates ``(a, b)`` with ``r ≤ 1`` (DESIGN.md formulas; both
    are unit length by construction, ``r`` is clipped to 1)."""
    r = np.hypot(a, b)
    d = np.empty(np.shape(a) + (3,))
    if layout == "angular":
        alpha = np.pi * np.minimum(r, 1.0)
        s = np.sin(alpha)
        np.divide(s, r, out=s, where=r > 1e-12)
        s[r <= 1e-12] = np.pi
        d[..., 0], d[..., 1], d[..., 2] = a * s, b * s, -np.cos(alpha)
    else:
        scale = 1.0 / np.maximum(r, 1.0)
        nz = np.sqrt(np.maximum(1.0 - (r * scale) ** 2, 0.0))
        d[..., 0], d[..., 1], d[..., 2] = 2.0 * nz * a * scale, 2.0 * nz * b * scale, 2.0 * nz * nz - 1.0
    return d


def _disk_moment(layout: str, a: np.ndarray, b: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``Σ_s weight · d(a_s, b_s)`` along the last axis, ``(..., 3)``: the weighted sum of
    :func:`_disk_dirs` without its ``(..., S, 3)`` array (the rim quadrature's hot spot)."""
    r = np.hypot(a, b)
    if layout == "angular":
        alpha = np.pi * np.minimum(r, 1.0)
        s = np.sin(alpha)
        np.divide(s, r, out=s, where=r > 1e-12)
        s[r <= 1e-12] = np.pi
        ws = weight * s
        z = -(weight * np.cos(alpha)).sum(axis=-1)
    else:
        scale = 1.0 / np.maximum(r, 1.0)
        nz = np.sqrt(np.maximum(1.0 - (r * scale) ** 2, 0.0))
        ws = weight * (2.0 * nz * scale)
        z = (weight * (2.0 * nz * nz - 1.0)).sum(axis=-1)
    return np.stack([(ws * a).sum(axis=-1), (ws * b).sum(axis=-1), z], axis=-1)


def _ball_pixel_moment(a: np.ndarray, b: np.ndarray, h: float) -> np.ndarray:
    """``∫ ω dΩ`` over mirror-ball pixels of side ``h`` centred at ``(a, b)`` and wholly inside
    the disk, ``(n, 3)``, in closed form (dΩ = 4 da db, ω = (2a n_z, 2b n_z, 2n_z² − 1) with
    n_z = √(1 − a² − b²)); near the rim, where n_z's slope grows without bound, as exact as the
    rectangle's corners (rounding ~1e-16 / h² relative)."""

    def g(c, t):  # ∫_0^t (c − u²)^{3/2} du
        root = np.sqrt(np.maximum(c - t * t, 0.0))
        return t * (5.0 * c - 2.0 * t * t) * root / 8.0 + 3.0 * c * c / 8.0 * np.arcsin(np.clip(t / np.sqrt(c), -1, 1))

    a0, a1, b0, b1 = a - 0.5 * h, a + 0.5 * h, b - 0.5 * h, b + 0.5 * h

    def side(p0, p1, q0, q1):  # 2 ∫∫ p n_z dp dq
        c0, c1 = 1.0 - p0 * p0, 1.0 - p1 * p1
        return (2.0 / 3.0) * (g(c0, q1) - g(c0, q0) - g(c1, q1) + g(c1, q0))

    mz = h * h - (2.0 / 3.0) * ((a1**3 - a0**3) * h + (b1**3 - b0**3) * h)
    return 4.0 * np.stack([side(a0, a1, b0, b1), side(b0, b1, a0, a1), mz], axis=-1)


def _disk_jac(layout: str, r: np.ndarray) -> np.ndarray:
    """``dΩ / (da db)`` at radius ``r``, 0 outside the disk (as :func:`layouts.disk_jacobian`)."""
    inside = r <= 1.0
    if layout == "angular":
        j = np.where(r > 1e-12, np.pi * np.sin(np.pi * np.minimum(r, 1.0)) / np.maximum(r, 1e-300), np.pi * np.pi)
    else:
        j = np.full(np.shape(r), 4.0)
    return np.where(inside, j, 0.0)


def _quadrant_area(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Signed area of ``{0 ≤ u ≤ x, 0 ≤ v ≤ y, u² + v² ≤ 1}`` (odd in ``x`` and in ``y``)."""
    sx, sy = np.sign(x), np.sign(y)
    x, y = np.minimum(np.abs(x), 1.0), np.minimum(np.abs(y), 1.0)
    m = np.minimum(x, np.sqrt(np.maximum(1.0 - y * y, 0.0)))

    def g(u):
        return 0.5 * (u * np.sqrt(np.maximum(1.0 - u * u, 0.0)) + np.arcsin(u))

    return sx * sy * (y * m + g(x) - g(m))


def _rim_zone(layout: str, h: float) -> float:
    """Pixels whose farthest corner lies beyond this radius are integrated by quadrature."""
    if layout == "angular":
        return 1.0 - 2.0 * h
    # A mirror ball's pixels stretch radially by 2 / √(1 − r²): beyond r = 0.98 a pixel spans
    # > 5× its central angle, so its moment is integrated too.
    return min(0.98, 1.0 - 2.0 * h)


def _rim_points(size: int) -> int:
    """Quadrature points per axis on rim pixels (more for tiny disks, whose rim pixels are large)."""
    return 8 if size >= 64 else 16 if size >= 8 else 48


def _disk_columns(size: int, y0: int, y1: int) -> int:
    """How many quadrant columns (from the centre out) of rows ``y0:y1`` (top half) touch the disk."""
    h = 2.0 / size
    c = -1.0 + h * (np.arange(size) + 0.5)
    b_near = max(float(-c[y1 - 1]) - 0.5 * h, 0.0)  # the block's row nearest the centre
    a_near = np.maximum(c[size // 2 :] - 0.5 * h, 0.0)
    return int(np.count_nonzero(a_near * a_near + b_near * b_near < 1.0))


def _disk_pixel(layout: str, h: float, a: np.ndarray, b: np.ndarray, zone: float):
    """``(omega, dirs (..., 3), mu)`` of fully covered disk pixels of side ``h`` centred at
    ``(a, b)`` (any shape, ``a, b ≥ 0``): the solid angle to fourth order, h² (j + h²/24 Δj)
    (the mirror ball's Jacobian is the constant 4), the centre direction, and the second-order
    moment ratio of the pixel's angular rectangle e_r × e_t.  Pixels past ``zone`` need the rim
    quadrature of :func:`_disk_quadrant` instead."""
    r = np.sqrt(a * a + b * b)
    rc = np.minimum(r, 1.0)
    dirs = np.empty(np.shape(a) + (3,))
    if layout == "angular":
        arg = np.pi * rc
        sn, cs = np.sin(arg), np.cos(arg)
        rs = np.maximum(rc, 1e-3)
        f = sn / rs  # sin(π r) / r
        fr = (np.pi * cs - f) / (rs * rs)  # f'/r = (π r cos − sin) / r³
        small = rc < 1e-3
        if np.any(small):  # the centre's few pixels: series
            f[small] = np.pi - np.pi**3 * rc[small] ** 2 / 6.0
            fr[small] = -(np.pi**3) / 3.0 + np.pi**5 * rc[small] ** 2 / 30.0
        hh = h * h
        omega = f * (hh * np.pi * (1.0 - np.pi**2 * hh / 24.0)) - fr * (hh * np.pi * hh / 24.0)
        dirs[..., 0], dirs[..., 1], dirs[..., 2] = a * f, b * f, -cs
        mu = (1.0 - (np.pi * h) ** 2 / 24.0) - (hh / 24.0) * f * f
    else:
        omega = np.full(np.shape(a), 4.0 * h * h)
        nz = np.sqrt(1.0 - rc * rc)
        scale = 1.0 / np.maximum(r, 1.0)
        dirs[..., 0], dirs[..., 1], dirs[..., 2] = 2.0 * nz * a * scale, 2.0 * nz * b * scale, 2.0 * nz * nz - 1.0
        nzc2 = np.maximum(1.0 - np.minimum(r, zone) ** 2, 1e-300)
        mu = 1.0 - (4.0 * h * h / nzc2 + 4.0 * nzc2 * h * h) / 24.0
    return omega, dirs, mu


def _disk_quadrant(layout: str, size: int, y0: int, y1: int, ncols: int | None = None, col0: int = 0):
    """Pixel samples of the top-right quadrant (``a, b ≥ 0``) of rows ``y0:y1 ≤ ⌈N/2⌉``.

    Returns ``(omega (r, M), dirs (r, M, 3), mu (r, M))`` for the ``M = ⌈N/2⌉`` columns
    ``N//2 … N − 1`` (columns ``col0 … ncols − 1`` of them when given, counted from the
    centre); ``omega`` is 0 outside the disk.  The other quadrants are mirror images
    (:func:`_disk_rows`).
    """
    h = 2.0 / size
    c = -1.0 + h * (np.arange(size) + 0.5)
    qc = c[size // 2 + col0 :] if ncols is None else c[size // 2 + col0 : size // 2 + ncols]
    a = np.broadcast_to(qc[None, :], (y1 - y0, qc.size))
    b = np.broadcast_to(-c[y0:y1, None], a.shape)
    r = np.sqrt(a * a + b * b)
    zone = _rim_zone(layout, h)
    omega, dirs, mu = _disk_pixel(layout, h, a, b, zone)
    # Pixels near, on or past the rim (their farthest corner beyond the zone; a superset is
    # picked from the centre radius, then the corners decide): quadrature over the covered part,
    # first moment from it; wholly outside: nothing.
    cand = np.nonzero(r > zone - 0.7072 * h)
    rim = np.zeros(a.shape, dtype=bool)
    if cand[0].size:
        ac, bc = a[cand], b[cand]
        far = np.hypot(ac + 0.5 * h, bc + 0.5 * h)
        near = np.hypot(np.maximum(ac - 0.5 * h, 0.0), np.maximum(bc - 0.5 * h, 0.0))
        outside = near >= 1.0
        omega[cand[0][outside], cand[1][outside]] = 0.0
        sel = (far > zone) & ~outside
        rim[cand[0][sel], cand[1][sel]] = True
    if np.any(rim):
        ar, br = a[rim], b[rim]
        m = np.empty(ar.shape + (3,))
        om = np.empty(ar.shape)
        # A mirror ball's pixels wholly inside the disk: the moment in closed form; the others
        # (an angular map's rim ring, every pixel the rim cuts): quadrature of the covered part.
        inner = (np.hypot(ar + 0.5 * h, br + 0.5 * h) <= 1.0) if layout == "mirrorball" else np.zeros(ar.shape, bool)
        if np.any(inner):
            m[inner] = _ball_pixel_moment(ar[inner], br[inner], h)
            om[inner] = 4.0 * h * h
        quad = ~inner
        if np.any(quad):
            aq, bq = ar[quad], br[quad]
            n_gl = _rim_points(size)
            g, w = _leggauss01(n_gl)
            ww = (w[:, None] * w[None, :]).ravel()
            sa = aq[:, None] + (h * np.repeat(g, n_gl))[None, :]
            sb = bq[:, None] + (h * np.tile(g, n_gl))[None, :]
            jac = _disk_jac(layout, np.hypot(sa, sb)) * ww[None, :]
            m[quad] = _disk_moment(layout, sa, sb, jac) * h * h
            om[quad] = jac.sum(axis=1) * h * h
        fallback = _disk_dirs(layout, ar, br)  # the rim direction nearest the pixel
        if layout == "mirrorball" and np.any(quad):
            # The covered area is known in closed form: scale the quadrature to it.
            aq, bq = ar[quad], br[quad]
            x0, x1, yb0, yb1 = aq - 0.5 * h, aq + 0.5 * h, bq - 0.5 * h, bq + 0.5 * h
            exact = 4.0 * np.abs(_quadrant_area(x1, yb1) - _quadrant_area(x0, yb1) - _quadrant_area(x1, yb0)
                                 + _quadrant_area(x0, yb0))
            mq, omq, fq = m[quad], om[quad], fallback[quad]
            mq *= np.where(omq > 0, exact / np.maximum(omq, 1e-300), 0.0)[:, None]
            mq[omq <= 0] = exact[omq <= 0, None] * fq[omq <= 0]
            m[quad], om[quad] = mq, exact
        norm = np.linalg.norm(m, axis=-1)
        ok = (om > 0) & (norm > 0)
        omega[rim] = np.maximum(om, 0.0)
        dirs[rim] = np.where(ok[:, None], m / np.maximum(norm, 1e-300)[:, None], fallback)
        mu[rim] = np.where(ok, np.minimum(norm / np.maximum(om, 1e-300), 1.0), 1.0)
    return omega, dirs, mu


def _mirror_maps(size: int, rows: np.ndarray):
    """Quadrant row / column of each pixel of ``rows`` and the signs of its ``a`` and ``b``."""
    x = np.arange(size)
    col = np.maximum(x, size - 1 - x) - size // 2
    sign_a = np.where(x < size // 2, -1.0, 1.0)
    qrow = np.minimum(rows, size - 1 - rows)
    sign_b = np.where(rows > size - 1 - rows, -1.0, 1.0)
    return qrow, col, sign_a, sign_b


def _disk_rows(layout: str, size: int, y0: int, y1: int):
    """Pixel samples of rows ``y0:y1`` of a disk image (from the mirrored top-right quadrant).

    Returns ``(omega (r, N), dirs (r, N, 3), mu (r, N))``; ``omega`` is 0 outside the disk.
    """
    qrow, col, sign_a, sign_b = _mirror_maps(size, np.arange(y0, y1))
    q0, q1 = int(qrow.min()), int(qrow.max()) + 1
    om, d, mu = _disk_quadrant(layout, size, q0, q1)
    r = qrow - q0
    om, d, mu = om[r][:, col], d[r][:, col], mu[r][:, col]
    d[..., 0] *= sign_a[None, :]
    d[..., 1] *= sign_b[:, None]
    return om, d, mu


def disk_row_solid_angles(layout: str, size: int, y0: int = 0, y1: int | None = None) -> np.ndarray:
    """Solid angles of rows ``y0:y1`` of an angular map or mirror ball, ``(y1 − y0, N) float64``.

    The same values as :func:`relightviewer.probe.layouts.disk_solid_angles` (to ~1e-9 sr per
    pixel), computed a block of rows at a time (memory O(rows · N)): 2 × 2 Gauss–Legendre points
    inside the disk, 8 × 8 on the pixels the rim cuts (the mirror ball's covered areas in closed
    form).
    """
    if layout not in _DISKS:
        raise InputError(f"disk solid angles are for 'angular' or 'mirrorball', not {layout!r}")
    size = check_int(size, "disk size", low=1)
    y1 = size if y1 is None else y1
    return _disk_rows(layout, size, y0, y1)[0]


def _cube_edges_f(size: int) -> np.ndarray:
    e = 2.0 * np.arange(size + 1) / size - 1.0
    return e


def cube_face_solid_angles(size: int, y0: int = 0, y1: int | None = None) -> np.ndarray:
    """Exact solid angles of rows ``y0:y1`` of one cube face, ``(y1 − y0, N) float64`` (closed form)."""
    size = check_int(size, "cube face size", low=1)
    y1 = size if y1 is None else y1
    e = _cube_edges_f(size)
    x, y = e[None, :], e[y0 : y1 + 1, None]
    f = np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))
    return f[1:, 1:] - f[:-1, 1:] - f[1:, :-1] + f[:-1, :-1]


@dataclass(frozen=True)
class PixelSource:
    """A probe in its own layout, read as pixel samples (see the module docstring).

    Attributes
    ----------
    image : (N, N, 3) or (6, N, N, 3) array
        The checked probe: a disk image, or the GL cube (crosses, strips and face files are
        rearranged to it, an exact texel permutation).
    layout : {"angular", "mirrorball", "cube"}
    size : int
        Disk side or cube face side ``N``.
    """

    image: np.ndarray
    layout: str
    size: int

    @property
    def pixel_count(self) -> int:
        """Pixels carrying light: the disk's ``π N² / 4`` (rounded) or the cube's ``6 N²``."""
        if self.layout == "cube":
            return 6 * self.size * self.size
        return max(1, round(math.pi / 4.0 * self.size * self.size))

    @property
    def equivalent_height(self) -> int:
        """Height of the 2:1 lat-long with the same number of pixels."""
        return max(1, round(math.sqrt(self.pixel_count / 2.0)))

    def quad_blocks(self, rows: int = 64) -> Iterator[tuple]:
        """The pixels four at a time, by the layout's mirror symmetry.

        Yields ``(directions (r, m, 3), omega (r, m), mu (r, m), radiance (4, r, m, 3) float64, axes)``
        (``omega`` may be 0 for a few pixels past a disk's rim: they weigh nothing):
        ``directions`` are those of one quadrant (a disk's ``a, b ≥ 0``; a cube face's
        ``s, t ≥ 0``) and ``radiance[m]`` the pixels at the mirror image ``m`` (bit 0: world
        axis ``axes[0]`` negated, bit 1: ``axes[1]`` negated).  Pixels on the mirror line of an
        odd-sized image are their own images: their ``omega`` is halved (quartered at the
        centre), so every pixel with ``Ω > 0`` is counted exactly once.  The geometry is computed
        for a quarter of the pixels only.
        """
        n = self.size
        half = n - n // 2
        cols = n // 2 + np.arange(half)  # quadrant columns
        mcols = n - 1 - cols
        col_w = np.where(cols == mcols, 0.5, 1.0)
        if self.layout == "cube":
            basis = cube_face_basis()
            c = 2.0 * (np.arange(n) + 0.5) / n - 1.0
            for face in range(6):
                ma, s_ax, t_ax = basis[face]
                axes = (int(np.flatnonzero(s_ax)[0]), int(np.flatnonzero(t_ax)[0]))
                for y0 in range(n // 2, n, rows):
                    y1 = min(n, y0 + rows)
                    qrows = np.arange(y0, y1)
                    om = cube_face_solid_angles(n, y0, y1)[:, n // 2 :]
                    om = om * col_w[None, :] * np.where(qrows == n - 1 - qrows, 0.5, 1.0)[:, None]
                    d = (ma[None, None, :] + c[None, cols, None] * s_ax[None, None, :]
                         + c[y0:y1, None, None] * t_ax[None, None, :])
                    d /= np.linalg.norm(d, axis=-1, keepdims=True)
                    mu = 1.0 - om / 12.0
                    img = self.image[face]
                    rad = _mirrored(img, qrows, n - 1 - qrows, cols, mcols)
                    yield d, om, mu, rad, axes
            return
        for q0 in range(0, half, rows):
            q1 = min(half, q0 + rows)
            qrows = np.arange(q0, q1)
            m = _disk_columns(n, q0, q1)  # the columns past the rim are skipped, not masked
            if m == 0:
                continue
            om, d, mu = _disk_quadrant(self.layout, n, q0, q1, m)
            om *= col_w[None, :m] * np.where(qrows == n - 1 - qrows, 0.5, 1.0)[:, None]
            rad = _mirrored(self.image, qrows, n - 1 - qrows, cols[:m], mcols[:m])
            yield d, om, mu, rad, (0, 1)

    def blocks(self, rows: int = 64) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """``(radiance (n, 3) float64, directions (n, 3), omega (n,), mu (n,))`` per block.

        Every pixel with ``Ω > 0`` once (pixels on an odd image's mirror lines as two or four
        samples of that pixel sharing its solid angle; some with ``Ω = 0`` past a disk's rim);
        the plain form of :meth:`quad_blocks`.
        """
        for d, om, mu, rad, axes in self.quad_blocks(rows):
            d, om, mu, rad = d.reshape(-1, 3), om.ravel(), mu.ravel(), rad.reshape(4, -1, 3)
            for m in range(4):
                dm = d.copy()
                if m & 1:
                    dm[:, axes[0]] *= -1.0
                if m & 2:
                    dm[:, axes[1]] *= -1.0
                yield rad[m], dm, om, mu


def _mirrored(img: np.ndarray, rows, mrows, cols, mcols) -> np.ndarray:
    """``(4, r, m, 3) float64``: ``img`` at (rows, cols), (rows, mcols), (mrows, cols), (mrows, mcols).

    Bit 0 of the index mirrors the column (the first axis of :meth:`PixelSource.quad_blocks`),
    bit 1 the row.  ``rows``, ``cols`` are ascending runs, ``mrows``, ``mcols`` their mirror
    images (descending), so every gather is a strided view.
    """
    r = slice(int(rows[0]), int(rows[-1]) + 1)
    c = slice(int(cols[0]), int(cols[-1]) + 1)
    mr = slice(int(mrows[0]), int(mrows[-1]) - 1 if mrows[-1] > 0 else None, -1)
    mc = slice(int(mcols[0]), int(mcols[-1]) - 1 if mcols[-1] > 0 else None, -1)
    out = np.empty((4, len(rows), len(cols), 3))
    out[0], out[1], out[2], out[3] = img[r, c], img[r, mc], img[mr, c], img[mr, mc]
    return out


def pixel_source(image, layout: str, *, finite: str = "raise", checked: bool = False) -> PixelSource:
    """A :class:`PixelSource` of a probe in one of :data:`SOURCE_LAYOUTS` (checked once).

    ``finite`` is the NaN/inf policy (:mod:`relightviewer.validate`); ``checked=True`` skips the
    scan when the caller has done it.
    """
    if layout not in SOURCE_LAYOUTS:
        raise InputError(f"pixel sources are {', '.join(SOURCE_LAYOUTS)}, not {layout!r}")
    arr = image if checked else check_probe(image, layout, dtype=None, finite=finite)
    if layout in _CUBE_FILES:
        from relightviewer.probe.convert import _cube_from_layout

        arr = _cube_from_layout(arr, layout)
    if layout in _DISKS:
        return PixelSource(arr, layout, int(arr.shape[0]))
    return PixelSource(arr, "cube", int(arr.shape[1]))


def _basis(d: np.ndarray, order: int) -> np.ndarray:
    """:func:`~relightviewer.diffuse.sh.sh_basis` at unit ``d (n, 3)``; bands ≤ 2 as the nine
    polynomials directly (the same values, a few times faster)."""
    if order > 2:
        return sh_basis(d, order)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    out = np.empty((d.shape[0], (order + 1) ** 2))
    k = SH9_BASIS_CONSTANTS
    out[:, 0] = k[0]
    if order >= 1:
        out[:, 1] = k[1] * y
        out[:, 2] = k[2] * z
        out[:, 3] = k[3] * x
    if order >= 2:
        out[:, 4] = k[4] * x * y
        out[:, 5] = k[5] * y * z
        out[:, 6] = k[6] * (3.0 * z * z - 1.0)
        out[:, 7] = k[7] * x * z
        out[:, 8] = k[8] * (x * x - y * y)
    return out


def source_sh_project(source: PixelSource, order: int = 2, *, rows: int | None = None) -> np.ndarray:
    """``L_k = Σ_i L_i Y_k(d_i) Ω_i`` over the source's pixels: ``((order + 1)², 3) float64``.

    The coefficients of :func:`relightviewer.diffuse.sh.sh_project` (same basis and index).
    """
    return scan_source(source, order, None, rows=rows)[0]


@lru_cache(maxsize=8)
def _row_band_solid_angles(height: int) -> np.ndarray:
    t = np.pi * np.arange(height + 1) / height
    return 2.0 * np.pi * (np.cos(t[:-1]) - np.cos(t[1:]))


def source_latlong_patches(source: PixelSource, height: int, *, rows: int | None = None) -> Patches:
    """Bin the source's pixels into a ``height × 2·height`` lat-long grid of :class:`Patches`.

    Each pixel's power ``L Ω`` and first moment ``L Ω μ d`` go whole into the patch containing
    ``d``, so the patches keep the exact power and first moment of the pixels; a patch's
    direction is its luminance centroid and its spread follows from ``|moment| / power``
    (pixel spreads included), as for an area-downsampled lat-long.
    """
    return scan_source(source, None, height, rows=rows)[1]


def _aggregate(d, om, mu, rad, k: int):
    """``k × k`` blocks of a 2-D sample block as single samples: the unit solid-angle centroid
    (where the block is binned), and the exact summed power and first moments of each mirror
    image (zero padding at the edges weighs nothing).

    Returns ``(d (n, 3), power (4, n, 3), moment (4, n, 3, 3))`` with ``moment[m, j, c]`` channel
    ``c``'s first-moment vector of block ``j`` in the quadrant's frame (mirror ``m``'s axis flips
    are applied by the caller, as for its direction).
    """
    r, m = om.shape
    rr, mm = -(-r // k) * k, -(-m // k) * k
    if (rr, mm) != (r, m):
        om = np.pad(om, ((0, rr - r), (0, mm - m)))
        mu = np.pad(mu, ((0, rr - r), (0, mm - m)), constant_values=1.0)
        d = np.pad(d, ((0, rr - r), (0, mm - m), (0, 0)), mode="edge")
        rad = np.pad(rad, ((0, 0), (0, rr - r), (0, mm - m), (0, 0)))
    a, b = rr // k, mm // k
    g = ((om * mu)[..., None] * d).reshape(a, k, b, k, 3).sum(axis=(1, 3))
    # Per block: (k², 12) power rows (4 mirror images × 3 channels) against (k², 3) μ·d.
    pw = (rad * om[None, ..., None]).reshape(4, a, k, b, k, 3).transpose(1, 3, 2, 4, 0, 5).reshape(a * b, k * k, 12)
    wd = (mu[..., None] * d).reshape(a, k, b, k, 3).transpose(0, 2, 1, 3, 4).reshape(a * b, k * k, 3)
    power = pw.sum(axis=1).reshape(a * b, 4, 3).transpose(1, 0, 2)
    moment = np.matmul(pw.transpose(0, 2, 1), wd).reshape(a * b, 4, 3, 3).transpose(1, 0, 2, 3)
    norm = np.linalg.norm(g, axis=-1)
    ok = norm > 0
    d_a = np.where(ok[..., None], g / np.where(ok, norm, 1.0)[..., None], d[::k, ::k])
    return d_a.reshape(-1, 3), power, moment


#: Samples binned per bincount pass (memory ~ 100 bytes each; one pass costs O(bins) besides).
_FLUSH = 1 << 19


def _flush(acc: np.ndarray, pending: list, n_bins: int) -> int:
    """Add the pending ``(bin index, (12, n) weights)`` blocks to ``acc (12, n_bins)``; empties the list."""
    if pending:
        idx = np.concatenate([i for i, _ in pending])
        w = np.concatenate([w for _, w in pending], axis=1)
        for k in range(12):
            acc[k] += np.bincount(idx, weights=w[k], minlength=n_bins)
        pending.clear()
    return 0


def _sh_parity(order: int) -> np.ndarray:
    """``(3, K)``: the sign of every ``Y_k`` under ``x → −x``, ``y → −y``, ``z → −z`` (a mirror
    image's contribution is ``Y_k(d)`` times ±1, so the basis is evaluated on one quadrant)."""
    probe = np.array([[0.3, 0.5, 0.8]]) / np.linalg.norm([0.3, 0.5, 0.8])
    y0 = sh_basis(probe, order)[0]
    parity = np.empty((3, y0.size))
    for ax in range(3):
        flipped = probe.copy()
        flipped[0, ax] *= -1.0
        parity[ax] = np.sign(sh_basis(flipped, order)[0] * y0)
    return parity


def _sh_pixels(coeffs: np.ndarray, d, om, rad, order: int, pa, pb) -> None:
    """Add ``Σ L Y_k(d) Ω`` of quadrant samples ``d (n, 3)``, ``om (n,)`` and their four mirror
    images' radiance ``rad (4, n, 3)`` to ``coeffs``; ``pa``, ``pb``: the parities of the two
    mirror axes."""
    basis = _basis(d, order)
    basis *= om[:, None]  # (n, K): Y_k(d) Ω
    # r0 + sa r1 + sb r2 + sa sb r3 for the four parity classes, as a butterfly
    u, v = rad[0] + rad[1], rad[0] - rad[1]
    w, z = rad[2] + rad[3], rad[2] - rad[3]
    for sa, sb, comb in ((1.0, 1.0, u + w), (1.0, -1.0, u - w), (-1.0, 1.0, v + z), (-1.0, -1.0, v - z)):
        ks = np.flatnonzero((pa == sa) & (pb == sb))
        if ks.size:
            coeffs[ks] += basis[:, ks].T @ comb


def _bin_samples(pending: list, d, p, mo, mu, axes, height: int, width: int) -> int:
    """Queue the 12 bin sums (power per channel, moment per channel and axis) of quadrant
    samples ``d (n, 3)`` and their four mirror images for :func:`_flush`; returns the count.

    ``p (4, n, 3)`` is the power per mirror image; ``mo (4, n, 3, 3)`` the moments in the
    quadrant's frame (None: single pixels, whose moments are ``p μ d``, ``mu (n,)``)."""
    x, y = direction_to_latlong(d, height, width)
    for m in range(4):
        dm, xm, ym = d, x, y
        flips = [axes[0]] if m & 1 else []
        flips += [axes[1]] if m & 2 else []
        if flips:
            dm = d.copy()
            for ax in flips:
                dm[:, ax] *= -1.0
                if ax == 0:
                    xm = width - xm
                elif ax == 1:
                    ym = height - ym
                else:
                    xm = np.mod(1.5 * width - xm, width)
        ix = np.clip(np.floor(xm).astype(np.int64), 0, width - 1)
        iy = np.clip(np.floor(ym).astype(np.int64), 0, height - 1)
        w = np.empty((12, dm.shape[0]))
        w[:3] = p[m].T
        if mo is None:
            pm = p[m] * mu[:, None]
            for ch in range(3):
                w[3 + 3 * ch : 6 + 3 * ch] = pm[:, ch][None, :] * dm.T
        else:
            sign = np.ones(3)
            for ax in flips:
                sign[ax] = -1.0
            w[3:] = (mo[m] * sign).reshape(-1, 9).T
        pending.append((iy * width + ix, w))
    return 4 * d.shape[0]


def _centre_spread(width):
    """Standard deviation of ``width`` pixel centres (pixel units): ``√((w² − 1)/12)``, the
    offset of :func:`_smooth_blocks`' fit points."""
    return np.sqrt((np.asarray(width, dtype=np.float64) ** 2 - 1.0) / 12.0)


def _block_weights(source: PixelSource, face, ua: np.ndarray, ub: np.ndarray, order: int | None) -> np.ndarray:
    """Per-pixel weights ``(…, K)`` — ``Ω``, ``Ω μ d`` (3) and, with ``order``, ``Ω Y_k(d)`` — of
    fully covered pixels centred at quadrant coordinates ``(ua, ub)`` (pixel units from the
    centre: ``a = h (ua + ½)``, ``b = h (ub + ½)``; any real values)."""
    n = source.size
    h = 2.0 / n
    a, b = h * (ua + 0.5), h * (ub + 0.5)
    if source.layout == "cube":
        ma, s_ax, t_ax = face
        x0, x1, y0, y1 = a - 0.5 * h, a + 0.5 * h, b - 0.5 * h, b + 0.5 * h

        def f(x, y):
            return np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))

        om = f(x1, y1) - f(x0, y1) - f(x1, y0) + f(x0, y0)
        d = ma + a[..., None] * s_ax + b[..., None] * t_ax
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        mu = 1.0 - om / 12.0
    else:
        om, d, mu = _disk_pixel(source.layout, h, a, b, _rim_zone(source.layout, h))
    k = 4 + ((order + 1) ** 2 if order is not None else 0)
    out = np.empty(np.shape(a) + (k,))
    out[..., 0] = om
    out[..., 1:4] = (om * mu)[..., None] * d
    if order is not None:
        out[..., 4:] = _basis(d.reshape(-1, 3), order).reshape(d.shape[:-1] + (-1,)) * om[..., None]
    return out


def _column_sums(q: np.ndarray, k: int, nblk: int) -> np.ndarray:
    """Sums of ``q (..., M, 3)`` weighted by :func:`_ramp_weights` over its first ``nblk`` column
    blocks of ``k`` (the last may be narrower: the quadrant's edge): ``(..., nblk, 3, 3)``."""
    nfull = min(nblk, q.shape[-2] // k)
    lead = q.shape[:-2]
    out = np.matmul(_ramp_weights(k, q.dtype), q[..., : nfull * k, :].reshape(lead + (nfull, k, 3)))
    if nblk > nfull:
        xp = q[..., nfull * k :, :]
        out = np.concatenate([out, np.matmul(_ramp_weights(xp.shape[-2], q.dtype), xp)[..., None, :, :]], axis=-3)
    return out


@lru_cache(maxsize=64)
def _ramp_weights(k: int, dtype=np.float64) -> np.ndarray:
    """``(3, k)``: ones, the centred ramp ``i − (k − 1)/2`` and its square."""
    r = np.arange(k) - 0.5 * (k - 1)
    w = np.stack([np.ones(k), r, r * r]).astype(dtype)
    w.flags.writeable = False  # cached
    return w


def _smooth_blocks(source: PixelSource, img, face, kr: int, u0: int, nrows: int, e0, e1, order, down: bool):
    """Power and moments of the four mirror images of the quadrant blocks
    ``[e0_j, e1_j) × [u0 + t kr, u0 + (t + 1) kr)``, ``t < nrows`` (pixel units from the centre),
    where the pixel weights are smooth: each weight ``w`` is replaced over a block by its
    quadratic fit in the pixel offsets ``Δa``, ``Δb`` from the block's centre (from ``w`` at the
    centre, ``±s`` along each axis and ``(+s, +s)``, ``s`` the pixel centres' spread
    :func:`_centre_spread`), so a block's sum of ``L w`` needs only the radiance sums
    ``Σ L Δa^p Δb^q`` (``p + q ≤ 2``) — one pass over the pixels as matrix products (float32 for a
    float32 probe, summing ``kr`` rows), the geometry at 6 points per block.  Exact for a
    constant radiance and a quadratic weight; the error is the weights' third derivatives times
    the block's size cubed.
    ``down``: the quadrant's rows run up the image (a disk's top half).

    Returns ``(d (n, 3), power (4, n, 3), moment (4, n, 3, 3), sh (4, K, 3) or None)`` for the
    ``n = nrows · nblk`` blocks: ``sh`` the blocks' SH projections summed, per mirror image, in
    the quadrant's frame.
    """
    n = source.size
    half = n // 2
    nblk = e0.size
    u1 = u0 + nrows * kr
    # Geometry: the weights at 6 points of every block: the centre, ±s along each axis, (+s, +s).
    ca, sa = 0.5 * (e0 + e1 - 1), _centre_spread(e1 - e0)
    cb, sb = u0 + kr * np.arange(nrows) + 0.5 * (kr - 1), float(_centre_spread(kr))
    oa, ob = np.array([0.0, 1.0, -1.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0, -1.0, 1.0])
    pts_a = np.broadcast_to((ca[None, :] + oa[:, None] * sa[None, :])[:, None, :], (6, nrows, nblk))
    pts_b = np.broadcast_to((cb[None, :] + ob[:, None] * sb)[:, :, None], (6, nrows, nblk))
    w = _block_weights(source, face, pts_a, pts_b, order).reshape(6, nrows * nblk, -1)
    sa_n = np.tile(sa, nrows)[:, None]
    sb_n = np.full_like(sa_n, sb)
    zero = np.zeros_like(w[0])

    def over(num, den):  # a one-pixel-wide block has no offsets: its terms multiply sums of 0
        return np.divide(num, den, out=zero.copy(), where=den > 0)

    # Fit terms, in the order of the radiance sums below: 1, Δa, Δb, Δa Δb, Δa²/2, Δb²/2.
    terms = np.stack([
        w[0],
        over(w[1] - w[2], 2.0 * sa_n),
        over(w[3] - w[4], 2.0 * sb_n),
        over(w[5] - w[1] - w[3] + w[0], sa_n * sb_n),
        over(w[1] - 2.0 * w[0] + w[2], sa_n * sa_n),
        over(w[3] - 2.0 * w[0] + w[4], sb_n * sb_n),
    ], axis=1)  # (n, 6, K)
    terms[:, 4:] *= 0.5
    # Radiance: the block rows and their mirror images as ascending image slices of the columns
    # in use, weighted by 1, Δb, Δb² (Δb in the quadrant's row direction), then by 1, Δa, Δa².
    wc, kc = int(e1[-1]), int(e1[0] - e0[0])  # columns in use; block width (the first is whole)
    rw = _ramp_weights(kr, img.dtype)
    up, dn = (half - u1, half - u0), (half + u0, half + u1)
    sums = np.empty((4, 6, nrows, nblk, 3))  # mirror, term, block row, block, channel
    for bit, (y0, y1) in enumerate((up, dn) if down else (dn, up)):
        x = img[y0:y1, half - wc : half + wc].reshape(nrows, kr, -1)
        if (y0, y1) == up:  # descending in the quadrant's rows: reversed blocks, odd terms negated
            q = np.matmul(rw * np.array([[1], [-1], [1]], img.dtype), x)[::-1]
        else:
            q = np.matmul(rw, x)
        q = q.reshape(nrows, 3, 2 * wc, 3)
        for mbit, qq in ((0, q[:, :, wc:]), (1, q[:, :, wc - 1 :: -1])):
            # (rows, 3 row weights, nblk, 3 column weights, 3), summed in the probe's precision
            out = _column_sums(qq, kc, nblk).astype(np.float64)
            sums[mbit | (bit << 1)] = (out[:, 0, :, 0], out[:, 0, :, 1], out[:, 1, :, 0], out[:, 1, :, 1],
                                       out[:, 0, :, 2], out[:, 2, :, 0])
    sums = sums.reshape(4, 6, nrows * nblk, 3)
    # Block sums of the patch weights (Ω, Ω μ d), then of the SH basis (summed over the blocks).
    vals = np.matmul(terms[:, :, :4].transpose(0, 2, 1)[None], sums.transpose(0, 2, 1, 3))  # (4, n, 4, 3)
    # The block's centroid (where it is binned): the mean of Ω μ d over its pixels.
    cen = terms[:, 0, 1:4] + terms[:, 4, 1:4] * (sa_n * sa_n) + terms[:, 5, 1:4] * (sb_n * sb_n)
    d = cen / np.linalg.norm(cen, axis=-1, keepdims=True)
    sh = None
    if order is not None:
        sh = sum(np.matmul(terms[:, t, 4:].T, sums[:, t]) for t in range(6))
    return d, vals[:, :, 0], vals[:, :, 1:4].transpose(0, 1, 3, 2), sh


#: Block rows summed together by :func:`_scan_blocks`.
_CHUNK_ROWS = 16


def _scan_blocks(source: PixelSource, k: int, order, coeffs, parity, pending, height: int, width: int,
                 n_bins: int, acc) -> None:
    """The binned patches (and SH bands ≤ 2) of an even-sized source from ``k × k`` pixel blocks,
    a band of :data:`_CHUNK_ROWS` block rows at a time: the blocks inside a disk's rim zone by
    :func:`_smooth_blocks`, those its rim zone cuts from their pixels (:func:`_disk_quadrant`,
    :func:`_aggregate`, exact), a cube's faces all smooth."""
    n = source.size
    half = n // 2
    h = 2.0 / n
    edges = np.minimum(np.arange(-(-half // k) + 1) * k, half)
    e0, e1 = edges[:-1], edges[1:]
    img_all = source.image
    if img_all.dtype not in (np.float32, np.float64):
        img_all = img_all.astype(np.float32)
    img_all = np.ascontiguousarray(img_all)
    disk = source.layout != "cube"
    if disk:
        faces = [(img_all, None, (0, 1))]
        zone = _rim_zone(source.layout, h)
    else:
        basis = cube_face_basis()
        faces = [(img_all[f], basis[f], (int(np.flatnonzero(basis[f][1])[0]), int(np.flatnonzero(basis[f][2])[0])))
                 for f in range(6)]
    # Bands of block rows (u0, rows per block, block rows), aligned as quad_blocks aligns them:
    # a disk's from its top edge (the narrower block row at the centre), a cube face's from the
    # centre (the narrower one at its edge).
    nfull, rest = divmod(half, k)
    start = rest if disk else 0
    bands = [(u, k, min(_CHUNK_ROWS, nfull - (u - start) // k))
             for u in range(start, start + nfull * k, _CHUNK_ROWS * k)]
    if rest:
        bands.insert(0, (0, rest, 1)) if disk else bands.append((nfull * k, rest, 1))
    n_pending = 0
    for img, face, axes in faces:
        pa, pb = (parity[axes[0]], parity[axes[1]]) if order is not None else (None, None)
        for u0, kr, nrows in bands:
            u1 = u0 + kr * nrows
            if disk:
                lo = u0 + kr * np.arange(nrows)
                js = int(np.count_nonzero(h * np.hypot(e1[None, :], lo[:, None] + kr) <= zone, axis=1).min())
                je = int(np.count_nonzero(h * np.hypot(e0[None, :], lo[:, None]) < 1.0, axis=1).max())
            else:
                js = je = e0.size
            if js:
                d, p, mo, sh = _smooth_blocks(source, img, face, kr, u0, nrows, e0[:js], e1[:js], order, down=disk)
                if height is not None:
                    n_pending += _bin_samples(pending, d, p, mo, None, axes, height, width)
                if order is not None:
                    coeffs += sh[0] + pa[:, None] * sh[1] + pb[:, None] * sh[2] + (pa * pb)[:, None] * sh[3]
            if je > js:
                c0, c1 = int(e0[js]), int(e1[je - 1])
                rows = np.arange(half - u1, half - u0)
                om, d2, mu = _disk_quadrant(source.layout, n, half - u1, half - u0, c1, col0=c0)
                cols = half + np.arange(c0, c1)
                rad = _mirrored(img, rows, n - 1 - rows, cols, n - 1 - cols)
                if order is not None:
                    _sh_pixels(coeffs, d2.reshape(-1, 3), om.ravel(), rad.reshape(4, -1, 3), order, pa, pb)
                if height is not None:
                    d, p, mo = _aggregate(d2, om, mu, rad, k)
                    n_pending += _bin_samples(pending, d, p, mo, None, axes, height, width)
            if n_pending >= _FLUSH:
                n_pending = _flush(acc, pending, n_bins)


def scan_source(source: PixelSource, order: int | None, height: int | None, *,
                rows: int | None = None, aggregate: bool = True,
                fit: bool = True) -> tuple[np.ndarray | None, Patches | None]:
    """One pass over the pixels: the SH projection up to ``order`` and/or the binned patches of
    ``height`` rows (either may be None).  ``aggregate``: patches much larger than the pixels
    bin ``k × k`` pixel blocks (each under 1/8 of a patch) instead of single pixels.

    ``fit``: with blocks (an even-sized source, ``order ≤ 2``) every block away from a disk's rim
    is summed with its pixel weights fitted over the block (:func:`_smooth_blocks`) instead of
    pixel by pixel: a few times faster, and its power, first moment and SH projection differ
    from the pixel-by-pixel sums by ~1e-8 relative (float32 radiance sums; the weights' third
    derivatives over a block of < 0.4° where the radiance varies inside it).  The SH is then
    taken from the same sums (pixel-centre directions, as without blocks).
    """
    if order is not None:
        order = _check_order(order)
        coeffs = np.zeros(((order + 1) ** 2, 3))
        parity = _sh_parity(order)
    else:
        coeffs = parity = None
    if height is not None:
        height = check_int(height, "patch grid height", low=1)
        width = 2 * height
        n_bins = height * width
        acc = np.zeros((12, n_bins))
        pending, n_pending = [], 0
    if rows is None:
        rows = max(8, (1 << 16) // max(1, source.size))  # ~64k geometry samples (256k pixels) a block
    # Coarse patch grids (auto's 64-row reference) bin k × k blocks of pixels, each as one sample
    # at its solid-angle centroid with its summed power, while a block stays under 1/8 of a patch.
    k_agg = 1
    if height is not None and aggregate:
        pixel_angle = math.sqrt(4.0 * math.pi / source.pixel_count)
        k_agg = max(1, int((math.pi / height) / (8.0 * pixel_angle)))
        if k_agg > 1:
            rows = max(k_agg, rows // k_agg * k_agg)
    # An SH projection alone sums blocks of up to 8 × 8 pixels too (under 0.5°: its basis is a
    # quadratic polynomial, fitted to ~1e-9) once the source is large.
    k_sh = max(1, min(8, source.size // 256)) if height is None and order is not None else 1
    if fit and max(k_agg, k_sh) > 1 and source.size % 2 == 0 and (order is None or order <= 2):
        if height is None:
            pending = acc = width = n_bins = None
        _scan_blocks(source, max(k_agg, k_sh), order, coeffs, parity, pending, height, width, n_bins, acc)
    else:
        for d2, om2, mu2, rad2, axes in source.quad_blocks(rows):
            d, om, mu, rad = d2.reshape(-1, 3), om2.ravel(), mu2.ravel(), rad2.reshape(4, -1, 3)
            if order is not None:
                _sh_pixels(coeffs, d, om, rad, order, parity[axes[0]], parity[axes[1]])
            if height is not None:
                if k_agg > 1:
                    d, p, mo = _aggregate(d2, om2, mu2, rad2, k_agg)
                else:
                    p, mo = rad * om[None, :, None], None  # (4, n, 3): power per mirror image
                n_pending += _bin_samples(pending, d, p, mo, mu, axes, height, width)
                if n_pending >= _FLUSH:
                    n_pending = _flush(acc, pending, n_bins)
    patches = None
    if height is not None:
        _flush(acc, pending, n_bins)
        acc = acc.T.reshape(height, width, 12)
        patches = _finish_patches(acc[..., 3:].reshape(height, width, 3, 3), acc[..., :3],
                                  _row_band_solid_angles(height))
    return (coeffs if order is not None else None), patches


def probe_sh_project(image, layout: str, order: int = 2, *, finite: str = "raise") -> np.ndarray:
    """SH radiance coefficients of a probe in any layout, straight from its pixels.

    ``latlong`` goes through :func:`relightviewer.diffuse.sh.sh_project` (exact pixel
    integrals); the other layouts through :func:`source_sh_project`.
    """
    if layout == "latlong":
        from relightviewer.diffuse.sh import sh_project

        return sh_project(image, order, finite=finite)
    return source_sh_project(pixel_source(image, layout, finite=finite), order)
