"""Ward 2003: translational alignment of hand-held brackets by median threshold bitmaps.

Each exposure is reduced to grey, thresholded at its own median (the median threshold bitmap,
MTB, which is nearly the same for every exposure whatever the camera response) and paired with
an exclusion bitmap that drops pixels within a few codes of the median (noise).  Shifts are found
coarse to fine on an image pyramid: at each level the shift from the coarser level is doubled and
the best of its 3×3 neighbours (fewest differing, non-excluded bits) is kept.

References
----------
.. [1] G. Ward, "Fast, Robust Image Registration for Compositing High Dynamic Range Photographs
   from Hand-Held Exposures", Journal of Graphics Tools 8(2):17–30, 2003.
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import InputError
from relightviewer.progress import ProgressFn, report

__all__ = ["mtb_shifts", "apply_shifts", "median_threshold_bitmap"]


def _grey(codes: np.ndarray) -> np.ndarray:
    c = codes.astype(np.float32)
    if codes.dtype == np.uint16:
        c *= 255.0 / 65535.0
    return (54.0 * c[..., 0] + 183.0 * c[..., 1] + 19.0 * c[..., 2]) / 256.0


def median_threshold_bitmap(grey: np.ndarray, exclusion: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """``(threshold bitmap, exclusion bitmap)`` of a grey image, both ``(H, W) bool``.

    The exclusion bitmap is True where the pixel is farther than ``exclusion`` codes from the
    median (the pixels that count).
    """
    med = float(np.median(grey))
    return grey > med, np.abs(grey - med) > exclusion


def _shift(a: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """``out[y, x] = a[y - dy, x - dx]`` with False outside."""
    out = np.zeros_like(a)
    h, w = a.shape
    if abs(dy) >= h or abs(dx) >= w:
        return out
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    out[yd, xd] = a[ys, xs]
    return out


def _pyramid(grey: np.ndarray, levels: int) -> list[np.ndarray]:
    pyr = [grey]
    for _ in range(levels):
        g = pyr[-1]
        h, w = (g.shape[0] // 2) * 2, (g.shape[1] // 2) * 2
        if h < 2 or w < 2:
            break
        g = g[:h, :w]
        pyr.append(0.25 * (g[0::2, 0::2] + g[1::2, 0::2] + g[0::2, 1::2] + g[1::2, 1::2]))
    return pyr


def mtb_shifts(
    codes,
    reference: int | None = None,
    max_shift: int = 64,
    exclusion: float = 4.0,
    progress: ProgressFn | None = None,
) -> np.ndarray:
    """Integer translation of each exposure that aligns it with the reference.

    Parameters
    ----------
    codes : list of P (H, W, 3) uint8/uint16 arrays
    reference : index of the reference exposure (default: the middle one of the list)
    max_shift : largest shift searched, in pixels (sets the pyramid depth)
    exclusion : half-width in 8-bit codes of the noise band around the median

    Returns
    -------
    shifts : (P, 2) int64 ``(dy, dx)``: aligned ``[y, x]`` = original ``[y − dy, x − dx]``.
    """
    P = len(codes)
    reference = P // 2 if reference is None else int(reference)
    if not 0 <= reference < P:
        raise InputError(f"reference exposure {reference} out of range 0..{P - 1}")
    h, w = codes[0].shape[:2]
    # coarsest level at least 16 pixels on its short side
    levels = max(0, min(int(np.ceil(np.log2(max(max_shift, 1)))), int(np.floor(np.log2(max(min(h, w), 1) / 16)))))
    ref_pyr = _pyramid(_grey(codes[reference]), levels)
    ref_bits = [median_threshold_bitmap(g, exclusion) for g in ref_pyr]
    shifts = np.zeros((P, 2), dtype=np.int64)
    for j in range(P):
        if j == reference:
            continue
        pyr = _pyramid(_grey(codes[j]), len(ref_pyr) - 1)
        dy = dx = 0
        for lev in range(len(pyr) - 1, -1, -1):
            tb, eb = median_threshold_bitmap(pyr[lev], exclusion)
            rtb, reb = ref_bits[lev]
            dy, dx = 2 * dy, 2 * dx
            best = None
            for ddy in (-1, 0, 1):
                for ddx in (-1, 0, 1):
                    sy, sx = dy + ddy, dx + ddx
                    diff = (rtb ^ _shift(tb, sy, sx)) & reb & _shift(eb, sy, sx)
                    err = int(np.count_nonzero(diff))
                    if best is None or err < best[0]:
                        best = (err, sy, sx)
            _, dy, dx = best
            if lev == 0:
                break
        shifts[j] = (dy, dx)
        report(progress, (j + 1) / P, "aligning")
    return shifts


def apply_shifts(codes, shifts) -> tuple[list, tuple[int, int, int, int]]:
    """Shift every exposure and crop all to the region every exposure covers.

    Returns ``(cropped views, (y0, y1, x0, x1))`` with the box in reference-frame pixels.
    """
    shifts = np.asarray(shifts, dtype=np.int64)
    h, w = codes[0].shape[:2]
    y0, y1 = int(max(0, shifts[:, 0].max())), int(min(h, h + shifts[:, 0].min()))
    x0, x1 = int(max(0, shifts[:, 1].max())), int(min(w, w + shifts[:, 1].min()))
    if y1 <= y0 or x1 <= x0:
        raise InputError(f"the exposures do not overlap after alignment (shifts {shifts.tolist()})")
    out = [c[y0 - dy : y1 - dy, x0 - dx : x1 - dx] for c, (dy, dx) in zip(codes, shifts)]
    return out, (y0, y1, x0, x1)
