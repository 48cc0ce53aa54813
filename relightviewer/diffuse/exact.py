"""Brute-force irradiance: direct summation over the probe's pixels, the reference method.

``E(n) = ∫ L(ω) max(0, n·ω) dω`` is summed over the pixels of a lat-long probe, each pixel
treated as a patch of constant radiance (the same reading of the image that
:func:`relightviewer.diffuse.sh.sh_project` integrates):

- the part of a patch in front of ``n`` contributes ``n · ∫ L ω dω`` — the first moment of the
  patch, computed in closed form per pixel, so a patch wholly above the horizon of ``n`` is
  summed *exactly*, whatever its size;
- a patch that straddles the horizon of ``n`` gets the clamp smoothed over its angular spread
  ``ρ`` (``max(0, t) + max(0, ρ − |t|)² / 4ρ``, the average of ``max(0, t + u)`` for ``u``
  uniform in ``[−ρ, ρ]``, with ``ρ² = 3 (1 − |∫ Y ω dω| / ∫ Y dω)`` matched to the luminance
  ``Y``'s second moment), which removes most of the discretisation error there.

The source may first be *area-downsampled* by an integer factor (``source_height``): each
coarse patch keeps the summed first moment of its fine pixels and its radiance-weighted spread,
so a sun inside a coarse patch still lights from the sun's own direction, and smooth probes
stay accurate at 64×32 or less.  Summation is float64 and chunked (bounded memory); the
result maps are float32.

References
----------
P. Debevec, "Rendering Synthetic Objects into Real Scenes", SIGGRAPH 1998 (diffuse convolution
of light probes).  R. Ramamoorthi and P. Hanrahan, SIGGRAPH 2001, §2 (the irradiance integral).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from relightviewer.errors import InputError
from relightviewer.probe.layouts import cube_directions, latlong_directions
from relightviewer.progress import ProgressFn, report
from relightviewer.validate import check_int, check_latlong

__all__ = [
    "LUMINANCE",
    "Patches",
    "latlong_pixel_moments",
    "latlong_patches",
    "source_factor",
    "box_downsample_latlong",
    "coarsen_patches",
    "kernel_sum",
    "clamped_cosine_kernel",
    "exact_irradiance",
    "exact_irradiance_map",
    "exact_irradiance_latlong",
    "output_directions",
    "MIN_SOURCE_HEIGHT",
]

#: Rec. 709 luminance weights (linear RGB).
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])

#: Probes smaller than this are refined by pixel replication (the same constant patches, finer
#: quadrature) before summation.
MIN_SOURCE_HEIGHT = 32


@dataclass(frozen=True)
class Patches:
    """A probe as ``N`` constant-radiance patches (the exact method's source).

    Attributes
    ----------
    directions : (N, 3) float64
        Unit luminance-weighted mean direction of each patch (the geometric one where dark).
    moment : (N, 3, 3) float64
        ``∫ L_c ω dω`` per patch: ``moment[j, c]`` is channel ``c``'s first-moment vector.
    power : (N, 3) float64
        ``∫ L_c dω`` per patch (radiance × sr).
    spread : (N,) float64
        Angular half-width ``ρ`` of the patch's luminance (radians, small-angle).
    height, width : int
        Lat-long size of the patch grid.
    """

    directions: np.ndarray
    moment: np.ndarray
    power: np.ndarray
    spread: np.ndarray
    height: int
    width: int

    @property
    def irradiance_weights(self) -> np.ndarray:
        """``(N, 3)``: ``d_j · moment[j, c]``, the weight of ``max(0, n·d_j)`` for irradiance."""
        return np.einsum("nk,nck->nc", self.directions, self.moment)


def _probe(latlong, finite: str = "raise") -> np.ndarray:
    """The diffuse modules' one input check: an (H, W, 3) lat-long probe (any width), float32 or
    float64 kept (the sums are float64 anyway), checked for NaN/inf once
    (:func:`relightviewer.validate.check_latlong`)."""
    return check_latlong(latlong, "probe", dtype=None, finite=finite)


def latlong_pixel_moments(height: int, width: int) -> tuple[np.ndarray, ...]:
    """Closed-form per-row and per-column integrals of the lat-long pixel patches.

    Returns ``(s2, cs, band, sphi, cphi, dphi)``: per row ``∫ sin²θ dθ``, ``∫ sinθ cosθ dθ``,
    ``cos θ0 − cos θ1`` (each ``(H,)``); per column ``∫ sin φ dφ``, ``∫ cos φ dφ`` (``(W,)``)
    and the column width ``Δφ``.  A pixel's first moment ``∫ ω dω`` is
    ``(s2·sphi, cs·Δφ, −s2·cphi)`` and its solid angle ``band·Δφ``.
    """
    t = np.pi * np.arange(height + 1) / height
    t0, t1 = t[:-1], t[1:]
    s2 = 0.5 * (t1 - t0) - 0.25 * (np.sin(2 * t1) - np.sin(2 * t0))
    cs = 0.5 * (np.sin(t1) ** 2 - np.sin(t0) ** 2)
    band = np.cos(t0) - np.cos(t1)
    p = 2.0 * np.pi * (np.arange(width + 1) / width - 0.5)
    p0, p1 = p[:-1], p[1:]
    sphi = np.cos(p0) - np.cos(p1)
    cphi = np.sin(p1) - np.sin(p0)
    return s2, cs, band, sphi, cphi, 2.0 * np.pi / width


def source_factor(height: int, width: int, source_height: int | None) -> int:
    """Integer box factor ``f`` (dividing both sides) giving the smallest source height ≥ ``source_height``."""
    if source_height is None or source_height >= height:
        return 1
    if source_height < 1:
        raise InputError(f"source height must be >= 1, not {source_height}")
    g = math.gcd(height, width)
    best = 1
    for f in range(1, g + 1):
        if g % f == 0 and height // f >= source_height:
            best = f
    return best


def latlong_patches(latlong: np.ndarray, source_height: int | None = None, *, min_height: int = MIN_SOURCE_HEIGHT,
                    rows_per_chunk: int | None = None) -> Patches:
    """Area-downsample a lat-long probe into :class:`Patches` (exact box sums of moments).

    Parameters
    ----------
    latlong : (H, W, 3) array_like
        Radiance.
    source_height : int, optional
        Wanted patch-grid height; the box factor is the largest integer dividing ``H`` and
        ``W`` that keeps at least this height (``None``: every pixel is a patch).
    min_height : int
        Probes lower than this are first refined by pixel replication (same function, finer
        patches), so a 2×1 probe is summed as accurately as a 64×32 one.
    rows_per_chunk : int, optional
        Rows converted to float64 at a time (default: about 16 MB of them); a patch taller
        than that is summed over several bands.
    """
    return _latlong_patches(_probe(latlong), source_height, min_height=min_height, rows_per_chunk=rows_per_chunk)


#: float64 radiance values per band of rows in :func:`_latlong_patches` (16 MB).
_BAND_VALUES = 1 << 21
#: Bytes a patch grid takes (moment, power, directions, spread and their temporaries).
_PATCH_BYTES = 200


def _latlong_patches(arr: np.ndarray, source_height: int | None = None, *, min_height: int = MIN_SOURCE_HEIGHT,
                     rows_per_chunk: int | None = None) -> Patches:
    """:func:`latlong_patches` of a checked probe (no validation)."""
    if arr.shape[0] < min_height:
        rep = -(-min_height // arr.shape[0])
        arr = np.repeat(np.repeat(arr, rep, axis=0), rep, axis=1)
    height, width = arr.shape[:2]
    f = source_factor(height, width, source_height)
    hc, wc = height // f, width // f
    _check_patch_budget(hc, wc, source_height)
    s2, cs, band, sphi, cphi, dphi = latlong_pixel_moments(height, width)
    # Column integrals over each f-wide block: Σ_g L · {1, sinφ, cosφ}-integrals, (H, wc, 3, 3).
    col_w = np.stack([np.full(width, dphi), sphi, cphi], axis=-1).reshape(wc, f, 3)
    row_w = np.stack([band, s2, cs], axis=-1).reshape(hc, f, 3)
    moment = np.zeros((hc, wc, 3, 3))
    power = np.zeros((hc, wc, 3))
    rows = max(1, int(rows_per_chunk) if rows_per_chunk is not None else _BAND_VALUES // (3 * width))
    # bands of whole patch rows (f divides them), or bands within one patch row when f is taller
    step = (rows // f) * f if rows >= f else next(k for k in range(rows, 0, -1) if f % k == 0)
    for y0 in range(0, height, step):
        y1 = min(height, y0 + step)
        block = np.asarray(arr[y0:y1], dtype=np.float64).reshape(y1 - y0, wc, f, 3)
        cols = np.matmul(block.transpose(0, 1, 3, 2), col_w)  # (h, wc, 3ch, [Σ, Σsin, Σcos])
        del block
        a0, g = y0 // f, min(f, y1 - y0)
        a1 = a0 + max(1, (y1 - y0) // f)
        cols = cols.reshape(a1 - a0, g, wc, 3, 3)
        rw = row_w.reshape(-1, 3)[y0:y1].reshape(a1 - a0, g, 3)  # (a, g, 3): band, s2, cs
        # power = Σ band·Δφ·L ; m_x = Σ s2·∫sinφ L ; m_y = Σ cs·Δφ·L ; m_z = −Σ s2·∫cosφ L
        power[a0:a1] += np.einsum("afbc,af->abc", cols[..., 0], rw[..., 0])
        moment[a0:a1, :, :, 0] += np.einsum("afbc,af->abc", cols[..., 1], rw[..., 1])
        moment[a0:a1, :, :, 1] += np.einsum("afbc,af->abc", cols[..., 0], rw[..., 2])
        moment[a0:a1, :, :, 2] -= np.einsum("afbc,af->abc", cols[..., 2], rw[..., 1])
    return _finish_patches(moment, power, band.reshape(hc, f).sum(axis=1) * 2.0 * np.pi)


def uneven_latlong_patches(arr: np.ndarray, hc: int, wc: int, *, rows_per_chunk: int | None = None) -> Patches:
    """Exact :class:`Patches` of a checked lat-long probe ``arr (H, W, 3)`` on a ``hc × wc`` grid
    of whole-pixel groups of nearly equal size (row ``a`` holds pixel rows
    ``round(a·H/hc) … round((a+1)·H/hc) − 1``, columns alike), for sizes no integer box factor
    reaches: 5792×2896 (2896 = 16·181) has no divisor grid between 181 rows and 1, so ``auto``
    could measure no exact candidate and fell back to a full-resolution sum (517 s, 12.8 GB).

    Moments and powers are the exact sums of the pixels' closed-form moments, as in
    :func:`latlong_patches`; only the groups' shapes differ by at most one pixel.
    """
    height, width = arr.shape[:2]
    if not (1 <= hc <= height and 1 <= wc <= width):
        raise InputError(f"an uneven patch grid {wc}x{hc} must be within the probe's {width}x{height} pixels")
    _check_patch_budget(hc, wc, hc)
    s2, cs, band, sphi, cphi, dphi = latlong_pixel_moments(height, width)
    col_w = np.stack([np.full(width, dphi), sphi, cphi], axis=-1)  # (W, 3)
    col_starts = np.rint(np.arange(wc) * width / wc).astype(np.int64)
    row_group = np.searchsorted(np.rint(np.arange(1, hc) * height / hc).astype(np.int64), np.arange(height),
                                side="right")  # (H,) the patch row of each pixel row
    row_w = np.stack([band, s2, cs], axis=-1)  # (H, 3)
    moment = np.zeros((hc, wc, 3, 3))
    power = np.zeros((hc, wc, 3))
    rows = max(1, int(rows_per_chunk) if rows_per_chunk is not None else _BAND_VALUES // (3 * width))
    for y0 in range(0, height, rows):
        y1 = min(height, y0 + rows)
        block = np.asarray(arr[y0:y1], dtype=np.float64)  # (h, W, 3)
        # per pixel row and patch column: Σ L·{Δφ, ∫sinφ, ∫cosφ}, (h, wc, 3ch, 3)
        cols = np.stack([np.add.reduceat(block * col_w[None, :, k, None], col_starts, axis=1) for k in range(3)],
                        axis=-1)
        del block
        g = row_group[y0:y1]
        starts = np.concatenate([[0], np.flatnonzero(np.diff(g)) + 1])
        rw = row_w[y0:y1]
        power[g[starts]] += np.add.reduceat(cols[..., 0] * rw[:, 0, None, None], starts, axis=0)
        moment[g[starts], :, :, 0] += np.add.reduceat(cols[..., 1] * rw[:, 1, None, None], starts, axis=0)
        moment[g[starts], :, :, 1] += np.add.reduceat(cols[..., 0] * rw[:, 2, None, None], starts, axis=0)
        moment[g[starts], :, :, 2] -= np.add.reduceat(cols[..., 2] * rw[:, 1, None, None], starts, axis=0)
    row_solid = np.add.reduceat(band, np.concatenate([[0], np.flatnonzero(np.diff(row_group)) + 1])) * 2.0 * np.pi
    return _finish_patches(moment, power, row_solid)


def _check_patch_budget(hc: int, wc: int, source_height: int | None) -> None:
    """Refuse, with one line, a patch grid that does not fit the memory budget (a full-resolution
    exact sum of a 16384×8192 probe would need ~25 GiB of float64 moments)."""
    from relightviewer.imageio.budget import ENV_VAR, format_bytes, memory_budget

    need = hc * wc * _PATCH_BYTES
    budget = memory_budget()
    if need > budget:
        what = "at full resolution" if source_height is None else f"over {hc} rows"
        raise InputError(f"exact irradiance {what} sums {wc}x{hc} patches, which needs {format_bytes(need)}, over "
                         f"the memory budget of {format_bytes(budget)}; give a source height (--source-height N "
                         f"rows) or set {ENV_VAR}")


def _finish_patches(moment: np.ndarray, power: np.ndarray, row_solid_angle: np.ndarray) -> Patches:
    """Directions and spreads from grid-shaped sums ``moment (hc, wc, 3, 3)``, ``power (hc, wc, 3)``."""
    hc, wc = power.shape[:2]
    moment = moment.reshape(-1, 3, 3)
    power = power.reshape(-1, 3)
    lum_m = np.einsum("c,nck->nk", LUMINANCE, moment)
    lum_p = power @ LUMINANCE
    norm = np.linalg.norm(lum_m, axis=-1)
    geo = latlong_directions(hc, wc).reshape(-1, 3)
    ok = (norm > 0) & (lum_p > 0) & np.isfinite(norm)
    directions = np.where(ok[:, None], lum_m / np.where(ok, norm, 1.0)[:, None], geo)
    # Spread: 1 − |mean ω| ≈ σ²/2 (σ² the 2-D angular variance); 1-D variance σ²/2 = ρ²/3.
    ratio = np.where(ok, norm / np.where(ok, lum_p, 1.0), 1.0)
    spread = np.sqrt(3.0 * np.clip(1.0 - ratio, 0.0, 1.0))
    if not np.all(ok):
        # Dark patches: the geometric spread of the pixel block (half its side).
        spread = np.where(ok, spread, 0.5 * np.sqrt(np.repeat(row_solid_angle / wc, wc)))
    return Patches(directions, moment, power, spread, hc, wc)


def coarsen_patches(patches: Patches, factor: int) -> Patches:
    """Sum ``factor × factor`` blocks of a patch grid (exact: moments and powers add)."""
    hc, wc = patches.height, patches.width
    if factor < 1 or hc % factor or wc % factor:
        raise InputError(f"box factor {factor} must divide the patch grid {wc}x{hc}")
    if factor == 1:
        return patches
    a, b = hc // factor, wc // factor
    moment = patches.moment.reshape(a, factor, b, factor, 3, 3).sum(axis=(1, 3))
    power = patches.power.reshape(a, factor, b, factor, 3).sum(axis=(1, 3))
    band = np.cos(np.pi * np.arange(a) / a) - np.cos(np.pi * np.arange(1, a + 1) / a)
    return _finish_patches(moment, power, band * 2.0 * np.pi)


def box_downsample_latlong(latlong: np.ndarray, factor: int) -> np.ndarray:
    """Solid-angle-weighted box downsample of a lat-long map by an integer ``factor``: float32.

    Each output pixel is the mean radiance over its ``factor × factor`` block weighted by the
    fine pixels' exact solid angles, so ``Σ L Δω`` (the power) is preserved exactly.
    """
    arr = _probe(latlong)
    height, width = arr.shape[:2]
    if factor < 1 or height % factor or width % factor:
        raise InputError(f"box factor {factor} must divide the probe size {width}x{height}")
    if factor == 1:
        return np.asarray(arr, dtype=np.float32).copy()
    _, _, band, _, _, _ = latlong_pixel_moments(height, width)
    hc, wc = height // factor, width // factor
    w = band.reshape(hc, factor)
    sums = np.einsum("afbgc,af->abc", np.asarray(arr, dtype=np.float64).reshape(hc, factor, wc, factor, 3), w)
    return (sums / (w.sum(axis=1)[:, None, None] * factor)).astype(np.float32)


def clamped_cosine_kernel(t: np.ndarray, spread: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``Σ_j [max(0, t) + max(0, ρ_j − |t|)² / (4ρ_j)] · weights[j]``: ``(m, C)``; overwrites ``t``.

    ``t`` is ``(m, n)`` (``n·d_j``), ``spread`` ``(n,)`` and ``weights`` ``(n, C)``.  The second
    term is the clamp averaged over ``u ∈ [−ρ, ρ]``; it is non-zero only within ``ρ`` of the horizon.
    """
    q = np.abs(t)
    np.subtract(spread, q, out=q)
    np.maximum(q, 0.0, out=q)
    np.square(q, out=q)
    np.maximum(t, 0.0, out=t)
    return t @ weights + q @ (weights / (4.0 * np.maximum(spread, 1e-300))[:, None])


def kernel_sum(
    directions: np.ndarray,
    patch_dirs: np.ndarray,
    weights: np.ndarray,
    kernel,
    *,
    block: int = 1 << 16,
    progress: ProgressFn | None = None,
    message: str = "summing",
) -> np.ndarray:
    """``out[i] = Σ_j kernel(n_i · d_j, j) · weights[j]``, chunked so memory stays bounded.

    Parameters
    ----------
    directions : (M, 3) float64
        Output directions.
    patch_dirs : (N, 3) float64
        Source patch directions.
    weights : (N, C) float64
        Per-patch weights.
    kernel : callable
        ``kernel(t, j0, j1, w) -> (m, C)``: the weighted sum over patches ``j0:j1`` given
        ``t = n·d (m, j1 − j0)`` (may be overwritten) and ``w = weights[j0:j1]``.
    block : int
        Entries of the ``(m, n)`` cosine matrix computed at once (float64).
    """
    m_total, n_total = directions.shape[0], patch_dirs.shape[0]
    out = np.zeros((m_total, weights.shape[1]))
    nb = min(n_total, max(256, block // 64))
    mb = max(1, min(m_total, block // nb))
    n_steps = -(-m_total // mb) * -(-n_total // nb)
    step = 0
    for i0 in range(0, m_total, mb):
        i1 = min(m_total, i0 + mb)
        d = directions[i0:i1]
        for j0 in range(0, n_total, nb):
            j1 = min(n_total, j0 + nb)
            t = d @ patch_dirs[j0:j1].T
            out[i0:i1] += kernel(t, j0, j1, weights[j0:j1])
            step += 1
        if progress is not None:
            report(progress, step / n_steps, message)
    return out


def output_directions(layout: str, size: int) -> np.ndarray:
    """Directions of an output map: ``(size, 2·size, 3)`` lat-long or ``(6, size, size, 3)`` cube."""
    size = check_int(size, "output size", low=1)
    if layout == "latlong":
        return latlong_directions(size)
    if layout == "cube":
        return cube_directions(size)
    raise InputError(f"irradiance maps are computed as 'latlong' or 'cube', not {layout!r}")


def exact_irradiance(
    latlong: np.ndarray,
    directions: np.ndarray,
    source_height: int | None = None,
    *,
    patches: Patches | None = None,
    progress: ProgressFn | None = None,
) -> np.ndarray:
    """Irradiance ``E(n)`` at unit ``directions (..., 3)`` by direct summation: ``(..., 3)`` float64.

    Parameters
    ----------
    latlong : (H, W, 3) array_like
        Radiance (ignored when ``patches`` is given).
    directions : (..., 3) array_like
        Unit normals, world axes.
    source_height : int, optional
        Area-downsample the source to about this height first (``None``: full resolution,
        the reference).  Cost is ``M · N`` for ``M`` directions and ``N`` source patches.
    patches : Patches, optional
        A pre-built source (reuse across calls).
    progress : callable, optional
        ``progress(fraction, message)``.
    """
    if patches is None:
        patches = _latlong_patches(_probe(latlong), source_height)
    d = np.asarray(directions, dtype=np.float64)
    message = f"exact irradiance from {patches.width}x{patches.height}"
    if d.ndim >= 3 and min(d.shape[-3:-1]) >= 4 and patches.height >= 24 and patches.width >= 24:
        out = _irradiance_tiled(d, patches, progress, message)
        return np.maximum(out, 0.0)
    flat = d.reshape(-1, 3)
    spread = patches.spread

    def kernel(t, j0, j1, w):
        return clamped_cosine_kernel(t, spread[j0:j1], w)

    out = kernel_sum(flat, patches.directions, patches.irradiance_weights, kernel, progress=progress, message=message)
    return np.maximum(out, 0.0).reshape(d.shape[:-1] + (3,))


def _tiles(shape2: tuple[int, int], tile: int) -> list[np.ndarray]:
    """Flat indices of a ``(rows, cols)`` grid cut into ``tile × tile`` tiles (edge tiles smaller)."""
    rows, cols = shape2
    idx = np.arange(rows * cols).reshape(rows, cols)
    return [idx[r : r + tile, c : c + tile].ravel() for r in range(0, rows, tile) for c in range(0, cols, tile)]


def _stacked(groups: list[np.ndarray]) -> np.ndarray | None:
    """``(G, n)`` index array when every group has the same size, else None."""
    return np.stack(groups) if len({len(g) for g in groups}) == 1 else None


def _cones(dirs: np.ndarray, groups: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Bounding cone (unit axis, half-angle) of each group of unit directions."""
    idx = _stacked(groups)
    if idx is not None:
        members = dirs[idx]  # (G, n, 3)
        axes = members.sum(axis=1)
    else:
        axes = np.stack([dirs[g].sum(axis=0) for g in groups])
    norm = np.linalg.norm(axes, axis=-1, keepdims=True)
    axes = np.where(norm > 1e-12, axes / np.maximum(norm, 1e-300), np.array([0.0, 1.0, 0.0]))
    if idx is not None:
        cos_min = np.einsum("gnk,gk->gn", members, axes).min(axis=1)
    else:
        cos_min = np.array([(dirs[g] @ a).min() for g, a in zip(groups, axes)])
    return axes, np.arccos(np.clip(cos_min, -1.0, 1.0)) + 1e-9


def _irradiance_tiled(directions: np.ndarray, patches: Patches, progress, message) -> np.ndarray:
    """Direct summation with tile pairs classified by bounding cones.

    For an output tile and a patch tile whose cones are wholly in front of each other's horizon
    (every ``n·d ≥ ρ``) the kernel is exactly linear, so the pair's sum is one small product
    with the tile's summed weights; wholly behind (every ``n·d ≤ −ρ``) it is exactly zero.  Only
    pairs near the horizon go through the full kernel — the same numbers as the plain sum, at a
    fraction of the cost.
    """
    grid_shape = directions.shape[:-1]
    lead = int(np.prod(grid_shape[:-2])) if len(grid_shape) > 2 else 1
    rows, cols = grid_shape[-2:]
    flat = directions.reshape(lead, rows * cols, 3)
    out_tile = 8 if min(rows, cols) >= 32 else 4
    out_groups = [np.asarray(f * rows * cols + t) for f in range(lead) for t in _tiles((rows, cols), out_tile)]
    dirs = flat.reshape(-1, 3)
    p_groups = _tiles((patches.height, patches.width), 4)
    o_axis, o_half = _cones(dirs, out_groups)
    p_axis, p_half = _cones(patches.directions, p_groups)
    p_idx = _stacked(p_groups)
    if p_idx is not None:
        rho_max = patches.spread[p_idx].max(axis=1)
    else:
        rho_max = np.array([patches.spread[g].max() for g in p_groups])
    gamma = np.arccos(np.clip(o_axis @ p_axis.T, -1.0, 1.0))  # (n_ot, n_pt)
    slack = o_half[:, None] + p_half[None, :]
    front = (gamma + slack <= np.pi) & (np.cos(np.minimum(gamma + slack, np.pi)) >= rho_max[None, :])
    back = (gamma - slack >= 0) & (np.cos(np.maximum(gamma - slack, 0.0)) <= -rho_max[None, :])
    weights = patches.irradiance_weights  # (N, 3)
    # Linear part: Σ_j (n·d_j) a_j = n · Σ_j d_j ⊗ a_j over each patch tile.
    if p_idx is not None:
        lin_tile = np.einsum("gnk,gnc->gkc", patches.directions[p_idx], weights[p_idx])
    else:
        lin_tile = np.stack([np.einsum("nk,nc->kc", patches.directions[g], weights[g]) for g in p_groups])
    lin = (front.astype(np.float64) @ lin_tile.reshape(len(p_groups), 9)).reshape(-1, 3, 3)
    # Patches in tile order, so that a tile is a contiguous run.
    perm = np.concatenate(p_groups)
    sizes = np.array([len(g) for g in p_groups])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    p_dirs, p_spread, p_w = patches.directions[perm], patches.spread[perm], weights[perm]
    uniform = bool(np.all(sizes == sizes[0]))
    out = np.zeros((dirs.shape[0], 3))
    for k, g in enumerate(out_groups):
        n = dirs[g]
        acc = n @ lin[k]
        near = np.nonzero(~(front[k] | back[k]))[0]
        if near.size:
            if uniform:
                j = (starts[near][:, None] + np.arange(sizes[0])[None, :]).ravel()
            else:
                j = np.concatenate([np.arange(starts[i], starts[i] + sizes[i]) for i in near])
            acc += clamped_cosine_kernel(n @ p_dirs[j].T, p_spread[j], p_w[j])
        out[g] = acc
        if progress is not None and (k % 64 == 63 or k == len(out_groups) - 1):
            report(progress, (k + 1) / len(out_groups), message)
    return out.reshape(directions.shape)


def exact_irradiance_map(
    latlong: np.ndarray,
    layout: str = "latlong",
    size: int = 64,
    source_height: int | None = None,
    *,
    patches: Patches | None = None,
    progress: ProgressFn | None = None,
    finite: str = "raise",
) -> np.ndarray:
    """Irradiance map by direct summation: ``(size, 2·size, 3)`` or ``(6, size, size, 3)`` float32.

    A full-resolution source into a lat-long map goes through the equivalent azimuthal
    convolution (:func:`exact_irradiance_latlong`, ~20× faster, same sum up to rounding);
    downsampled sources and cube maps are summed directly (:func:`exact_irradiance`).
    ``finite`` is the NaN/inf policy for ``latlong`` (:mod:`relightviewer.validate`; ``"allow"``
    when the caller has checked it).
    """
    if patches is None:
        latlong = _probe(latlong, finite)
    return _exact_irradiance_map(latlong, layout, size, source_height, patches=patches, progress=progress)


def _exact_irradiance_map(arr, layout, size, source_height=None, *, patches=None, progress=None) -> np.ndarray:
    """:func:`exact_irradiance_map` of a checked probe ``arr`` (no validation)."""
    dirs = output_directions(layout, size)
    wo = 2 * int(size)
    if patches is None:
        h, w = arr.shape[:2]
        if h < MIN_SOURCE_HEIGHT:
            rep = -(-MIN_SOURCE_HEIGHT // h)
            h, w = h * rep, w * rep
        if layout == "latlong" and source_factor(h, w, source_height) == 1 and max(w, wo) % min(w, wo) == 0:
            return _exact_irradiance_latlong(arr, size, progress=progress)
        patches = _latlong_patches(arr, source_height)
    elif layout == "latlong" and arr is not None and max(patches.width, wo) % min(patches.width, wo) == 0 \
            and patches.height == max(np.shape(arr)[0], MIN_SOURCE_HEIGHT):
        return _exact_irradiance_latlong(None, size, patches=patches, progress=progress)
    return exact_irradiance(None, dirs, patches=patches, progress=progress).astype(np.float32)


def _row_patch_geometry(height: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row of a lat-long grid: ``(cos α, sin α, |m|)`` of a pixel's first moment and its spread ρ.

    A pixel centred at azimuth ``φ`` has first moment ``∫ ω dω = |m| (sin α sin φ, cos α, −sin α cos φ)``
    (the same for every column, rotated); ``ρ = √(3 (1 − |m| / Ω))``.
    """
    s2, cs, band, _, _, dphi = latlong_pixel_moments(height, width)
    horiz = s2 * 2.0 * np.sin(0.5 * dphi)
    vert = cs * dphi
    norm = np.hypot(horiz, vert)
    solid = band * dphi
    spread = np.sqrt(3.0 * np.clip(1.0 - norm / solid, 0.0, 1.0))
    return np.stack([vert / norm, horiz / norm, norm], axis=-1), spread, solid


def exact_irradiance_latlong(
    latlong: np.ndarray,
    size: int = 64,
    source_height: int | None = None,
    *,
    patches: Patches | None = None,
    progress: ProgressFn | None = None,
) -> np.ndarray:
    """Exact irradiance into a lat-long map by azimuthal convolution (FFT): ``(size, 2·size, 3)`` float32.

    The sum of :func:`exact_irradiance`, organised as a circular convolution in azimuth for
    every pair of output and source rows: ``H_out · h_src · W log W`` operations instead of
    ``H_out W_out · h_src w_src`` (a full 1024×512 probe into 128×64 in well under a second).
    Each source patch's first moment ``V`` is written in the patch's geometric frame
    ``(e_r, e_θ, e_φ)``; the patch contributes
    ``v_r·c(n·e_r) + c'(n·e_r)·(v_θ n·e_θ + v_φ n·e_φ)`` with ``c`` the smoothed clamp — the
    first-order expansion of ``|V|·c(n·V/|V|)`` — so a sun inside a coarse patch still lights
    from its own direction.  Output and source widths must divide one another (otherwise use
    :func:`exact_irradiance_map`, which falls back to direct summation).
    """
    return _exact_irradiance_latlong(None if patches is not None else _probe(latlong), size, source_height,
                                     patches=patches, progress=progress)


def _exact_irradiance_latlong(arr, size=64, source_height=None, *, patches=None, progress=None,
                              first_order: bool | None = None) -> np.ndarray:
    """:func:`exact_irradiance_latlong` of a checked probe ``arr`` (no validation).

    ``first_order``: include the first-order terms of patches whose moment is not along their
    geometric centre (None: when any is; False: never — each patch's ``V·e_r`` at its centre).
    """
    lean = None
    if patches is None:
        if arr.shape[0] < MIN_SOURCE_HEIGHT:
            rep = -(-MIN_SOURCE_HEIGHT // arr.shape[0])
            arr = np.repeat(np.repeat(arr, rep, axis=0), rep, axis=1)
        if source_factor(arr.shape[0], arr.shape[1], source_height) == 1:
            lean = arr  # full resolution: V = L·m exactly, no patch records needed (memory)
        else:
            patches = _latlong_patches(arr, source_height)
    hs, ws = (lean.shape[0], lean.shape[1]) if lean is not None else (patches.height, patches.width)
    ho, wo = int(size), 2 * int(size)
    grid = max(ws, wo)
    if grid % ws or grid % wo:
        raise InputError(f"lat-long widths {ws} (source) and {wo} (output) must divide one another for the FFT path")
    geo, spread, _ = _row_patch_geometry(hs, ws)
    ca, sa = geo[:, 0], geo[:, 1]
    if lean is not None:
        v_r = np.asarray(lean, dtype=np.float64) * geo[:, 2][:, None, None]  # V·e_r = L |m|
        first_order = False
    else:
        phi = 2.0 * np.pi * ((np.arange(ws) + 0.5) / ws - 0.5)
        sp, cp = np.sin(phi)[None, :, None], np.cos(phi)[None, :, None]
        mom = patches.moment.reshape(hs, ws, 3, 3)  # [..., channel, xyz]
        mx, my, mz = mom[..., 0], mom[..., 1], mom[..., 2]
        a_, c_ = sa[:, None, None], ca[:, None, None]
        v_r = mx * a_ * sp + my * c_ - mz * a_ * cp
        v_t = mx * c_ * sp - my * a_ - mz * c_ * cp
        v_p = mx * cp + mz * sp
        # Full-resolution (or uniform) patches have V ∥ e_r: the first-order kernels are skipped.
        if first_order is None:
            first_order = bool(max(np.abs(v_t).max(), np.abs(v_p).max()) > 1e-9 * np.abs(v_r).max(initial=0.0))
    sigs = [v_r, v_t, v_p] if first_order else [v_r]  # each (hs, ws, 3 channels)
    if ws >= wo:
        r = ws // wo
        offset = np.arange(grid) + 0.5 * (r - 1)  # Δφ index for conv[r·i]
    else:
        r = wo // ws
        offset = np.arange(grid) - 0.5 * (r - 1)
        for i, v in enumerate(sigs):
            stuffed = np.zeros((hs, grid, 3))
            stuffed[:, ::r] = v
            sigs[i] = stuffed
    delta = 2.0 * np.pi * offset / grid
    cos_d, sin_d = np.cos(delta), np.sin(delta)
    # (nk, hs, 3) per term: frequency-major for the batched matrix products below.
    sig_hats = [np.ascontiguousarray(np.fft.rfft(v, axis=1).transpose(1, 0, 2)) for v in sigs]
    theta_o = np.pi * (np.arange(ho) + 0.5) / ho
    st_o, ct_o = np.sin(theta_o)[:, None, None], np.cos(theta_o)[:, None, None]
    nk = grid // 2 + 1
    e_hat = np.zeros((nk, ho, 3), dtype=np.complex128)
    chunk = max(1, (1 << 20) // (ho * grid))
    for s0 in range(0, hs, chunk):
        s1 = min(hs, s0 + chunk)
        a = sa[None, s0:s1, None]
        c = ca[None, s0:s1, None]
        rho = spread[None, s0:s1, None]
        t = (st_o * a) * cos_d + ct_o * c  # n·e_r, (ho, s, grid)
        if first_order:
            step = np.clip((t + rho) / (2.0 * np.maximum(rho, 1e-300)), 0.0, 1.0)  # c'(t)
            k_t = step * ((st_o * c) * cos_d - ct_o * a)  # c'·n·e_θ
            k_p = step * (st_o * sin_d)  # c'·n·e_φ
        else:
            k_t = k_p = None
        q = np.abs(t)
        np.subtract(rho, q, out=q)
        np.maximum(q, 0.0, out=q)
        np.square(q, out=q)
        q /= 4.0 * np.maximum(rho, 1e-300)
        np.maximum(t, 0.0, out=t)
        t += q  # c(t)
        for kern, sig_hat in zip((t, k_t, k_p), sig_hats):
            k_hat = np.fft.rfft(kern, axis=-1).transpose(2, 0, 1)  # (nk, ho, s)
            e_hat += np.matmul(k_hat, sig_hat[:, s0:s1])
        report(progress, s1 / hs, f"exact irradiance from {ws}x{hs}")
    conv = np.fft.irfft(e_hat, n=grid, axis=0).transpose(1, 0, 2)  # (ho, grid, 3)
    out = conv[:, :: grid // wo] if ws >= wo else conv
    return np.maximum(out, 0.0).astype(np.float32)
