"""Choosing the pixels whose codes feed the response-curve fit.

Debevec & Malik solve for ``g`` from a few pixels seen in every exposure.  Good samples

- cover the whole irradiance range (so every code ``z`` is seen in some exposure),
- are spread over the image (no single object dominates),
- lie in **flat** regions, so a small misregistration or lens blur between exposures does not
  change the code (Debevec's thesis, §2.2: "selected by hand from regions of low intensity
  variance"),
- avoid pixels the user excludes with a mask or a key colour (Debevec's memorial stack paints
  unregistered borders pure blue).

:func:`select_samples` does this on a candidate lattice: it scores each candidate's local
gradient (weighted over the exposures where it is not clipped), bins candidates by a brightness
key that is monotone in irradiance for *any* monotone response (the sum of its codes over all
exposures), and takes the flattest candidate of each spatial cell per brightness level, level by
level, so the levels share the sample budget evenly.
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import InputError, ShapeMismatchError

__all__ = ["select_samples", "gather_samples", "excluded_pixels"]


def excluded_pixels(codes, mask=None, exclude_color=None, ys=None, xs=None) -> np.ndarray:
    """Boolean "do not use" flags for pixels (all, or those at ``ys, xs``).

    ``mask`` is ``(H, W)`` bool, True = excluded (or a numeric image, non-zero = excluded);
    ``exclude_color`` is an RGB code triple; a pixel showing it in any exposure is excluded.
    """
    h, w = codes[0].shape[:2]
    if ys is None:
        ys, xs = np.mgrid[0:h, 0:w]
    out = np.zeros(np.shape(ys), dtype=bool)
    if mask is not None:
        m = np.asarray(mask)
        if m.ndim == 3:
            m = m.any(axis=2) if m.dtype == bool else m.max(axis=2)
        if m.shape != (h, w):
            raise ShapeMismatchError(f"the mask is {m.shape[1]}x{m.shape[0]} but the images are {w}x{h}")
        out |= m[ys, xs].astype(bool)
    if exclude_color is not None:
        key = np.asarray(exclude_color).reshape(-1)
        if key.size != 3:
            raise InputError(f"an exclude colour needs three codes R,G,B, got {key.tolist()}")
        for c in codes:
            out |= np.all(c[ys, xs] == key.astype(c.dtype), axis=-1)
    return out


def select_samples(
    codes,
    n_samples: int = 4096,
    mask=None,
    exclude_color=None,
    n_levels: int = 64,
    max_candidates: int = 32768,
    bit_depth: int = 8,
    empty_ok: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Pick up to ``n_samples`` pixels for the response fit.

    Parameters
    ----------
    codes : list of P (H, W, 3) uint8/uint16 arrays
    n_samples : int
        Pixels wanted (each contributes P equations per channel).
    mask, exclude_color : see :func:`excluded_pixels`
    n_levels : int
        Brightness levels that share the budget evenly.
    max_candidates : int
        Size of the candidate lattice (bounds the cost on large images).
    empty_ok : bool
        Return no samples (instead of an InputError) when every pixel is clipped or excluded.

    Returns
    -------
    ys, xs : (N,) int64 pixel rows and columns, ``N <= n_samples``.
    """
    h, w = codes[0].shape[:2]
    top_code = 2**bit_depth - 1
    top = float(top_code)
    interior = h >= 3 and w >= 3
    if interior:
        step = max(1, int(np.floor(np.sqrt((h - 2) * (w - 2) / max(int(max_candidates), 1)))))
        y0, x0 = 1 + (step - 1) // 2, 1 + (step - 1) // 2
        ny, nx = len(range(y0, h - 1, step)), len(range(x0, w - 1, step))
    else:
        step, y0, x0, ny, nx = 1, 0, 0, h, w

    def grid(c, dy=0, dx=0):
        ya, xa = y0 + dy, x0 + dx
        return c[ya : ya + step * (ny - 1) + 1 : step, xa : xa + step * (nx - 1) + 1 : step]

    yy = y0 + step * np.arange(ny)
    xx = x0 + step * np.arange(nx)
    ys, xs = (a.ravel() for a in np.meshgrid(yy, xx, indexing="ij"))

    key = np.zeros((ny, nx))
    grad = np.zeros((ny, nx), dtype=np.float32)
    wsum = np.zeros((ny, nx), dtype=np.float32)
    informative = np.zeros((ny, nx), dtype=bool)
    def lum_of(c, dy=0, dx=0):
        v = grid(c, dy, dx)
        return v[..., 0].astype(np.int32) + v[..., 1] + v[..., 2]

    for c in codes:
        centre = grid(c)
        lum = lum_of(c)
        key += lum
        # a candidate is informative when some channel is unclipped in this exposure
        for ch in range(3):  # integer bounds: the same test as ``v < top`` without a float cast
            v = centre[..., ch]
            informative |= (v > 0) & (v < top_code)
        if interior:
            gx = np.abs(lum_of(c, 0, 1) - lum_of(c, 0, -1))
            gy = np.abs(lum_of(c, 1, 0) - lum_of(c, -1, 0))
            lf = lum.astype(np.float32) / 3.0
            wt = np.minimum(lf, top - lf) / (top / 2)
            grad += wt * (gx + gy)
            wsum += wt
    key, grad, wsum, informative = key.ravel(), grad.ravel(), wsum.ravel(), informative.ravel()
    score = grad / np.maximum(wsum, 1e-12)
    valid = informative & ~excluded_pixels(codes, mask, exclude_color, ys, xs)
    if not np.any(valid) and empty_ok:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if not np.any(valid):
        raise InputError(
            "no usable pixels for the response fit: every pixel is clipped in every exposure or excluded"
        )
    ys, xs, key, score = ys[valid], xs[valid], key[valid], score[valid]
    n_samples = int(n_samples)
    if ys.size <= n_samples:
        return ys.astype(np.int64), xs.astype(np.int64)

    lo, hi = key.min(), key.max()
    level = np.minimum(((key - lo) / max(hi - lo, 1e-12) * n_levels).astype(np.int64), n_levels - 1)
    per_level = max(1, n_samples // n_levels)
    g = max(1, int(np.ceil(np.sqrt(per_level * 2))))
    gy_n = max(1, int(round(g * np.sqrt(h / w))))
    gx_n = max(1, int(round(g * np.sqrt(w / h))))
    cell = (ys * gy_n // h) * gx_n + (xs * gx_n // w)
    # rank of each candidate within its (level, cell) group by flatness
    by_score = _stable_argsort(score)
    order = _sort_by(score, level * (gy_n * gx_n) + cell, by_score)
    grp = level[order] * (gy_n * gx_n) + cell[order]
    starts = np.r_[0, np.flatnonzero(np.diff(grp)) + 1]
    rank = np.arange(order.size) - np.repeat(starts, np.diff(np.r_[starts, order.size]))
    rank_of = np.empty(order.size, dtype=np.int64)
    rank_of[order] = rank
    # within a level: best of each cell first (flattest cells first), then second-bests, ...
    order = _sort_by(score, level * (int(rank_of.max()) + 1) + rank_of, by_score)
    lev_sorted = level[order]
    lstarts = np.searchsorted(lev_sorted, np.arange(n_levels))
    pos_in_level = np.arange(order.size) - lstarts[lev_sorted]
    counts = np.bincount(lev_sorted, minlength=n_levels)
    # water-filling: levels with few candidates give their share to the others
    quota = _water_fill(counts, n_samples)
    take = order[pos_in_level < quota[lev_sorted]]
    return ys[take].astype(np.int64), xs[take].astype(np.int64)


def _stable_argsort(values: np.ndarray) -> np.ndarray:
    """``np.argsort(values, kind="stable")`` of non-negative integers or floats (ties in index
    order), as a least-significant-digit radix sort: one stable argsort of 16-bit digits per 16
    bits of the largest key (numpy radix-sorts 16-bit integers: ~0.15 ms per pass on 32k keys,
    where a stable argsort of 32k float32 scores takes ~2.5 ms and an int64 one ~1.7 ms).  Other
    values (negative, NaN) take numpy's own stable sort."""
    v = np.asarray(values).reshape(-1)
    if v.dtype.kind == "f":
        if v.size == 0 or not (v.min() >= 0):  # negative or NaN: the bit patterns do not sort
            return np.argsort(v, kind="stable")
        v = v + v.dtype.type(0)  # -0.0 -> +0.0 (they tie; their bits do not)
        v = v.view(np.dtype(f"u{v.dtype.itemsize}"))
    elif v.dtype.kind == "i":
        if v.size and v.min() < 0:
            return np.argsort(v, kind="stable")
    elif v.dtype.kind != "u":
        return np.argsort(v, kind="stable")
    perm = np.arange(v.size)
    top = int(v.max()) if v.size else 0
    shift = 0
    while shift == 0 or top >> shift:
        digit = v if shift == 0 else v[perm]
        digit = ((digit >> shift) & 0xFFFF).astype(np.uint16)
        perm = perm[np.argsort(digit, kind="stable")]
        shift += 16
    return perm


def _sort_by(score: np.ndarray, group: np.ndarray, by_score: np.ndarray | None = None) -> np.ndarray:
    """``np.lexsort((score, group))`` (by integer group, then score, ties in index order): a stable
    sort by group of the candidates in score order (``by_score``, :func:`_stable_argsort` of
    ``score``; pass it when sorting by several groups), both radix sorts of 16-bit digits.
    lexsort's indirect merge sorts cost ~10x more on 40k candidates."""
    if by_score is None:
        by_score = _stable_argsort(score)
    return by_score[_stable_argsort(np.asarray(group).reshape(-1)[by_score])]


def _water_fill(counts: np.ndarray, total: int) -> np.ndarray:
    """Largest equal share ``q`` with ``sum(min(counts, q)) <= total``, topped up to ``total``."""
    counts = np.asarray(counts, dtype=np.int64)
    lo, hi = 0, int(counts.max())
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if np.minimum(counts, mid).sum() <= total:
            lo = mid
        else:
            hi = mid - 1
    quota = np.minimum(counts, lo)
    spare = total - int(quota.sum())
    for i in np.flatnonzero(counts > quota):
        if spare <= 0:
            break
        quota[i] += 1
        spare -= 1
    return quota


def gather_samples(codes, ys: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """Codes of the sampled pixels in every exposure: ``(N, P, 3)`` of the input dtype."""
    return np.stack([c[ys, xs] for c in codes], axis=1)
