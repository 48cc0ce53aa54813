"""Hand-held brackets beyond translation: a homography per exposure, through OpenCV.

Exposures differ by a non-linear response and by clipping, so each is first replaced by the
*rank* of its pixels' brightness (0 .. 1): for one scene and a monotone response the ranks agree
in every exposure except where one clips, and clipped or black pixels are left out.  Each exposure
is fitted to its neighbour in time (they share the most unclipped pixels), the fits chained to the
reference, the exposure with the median time, whose frame the merged result keeps, cropped to
the rectangle every warped exposure covers.

A fit: blocks of the frame are matched by phase correlation (from no motion and from Ward's MTB
translation, :mod:`.align_mtb`), a homography is fitted to the block shifts by RANSAC, so blocks
of moving clouds, people or leaves are outliers, and refined by Evangelidis & Psarakis's enhanced
correlation coefficient (``cv2.findTransformECC``) on the inlier blocks only.  A homography that
explains hardly more blocks than one translation gives way to the translation.

References
----------
G. D. Evangelidis and E. Z. Psarakis, "Parametric image alignment using enhanced correlation
coefficient maximization", IEEE TPAMI 30(10), 2008.
"""

from __future__ import annotations

import warnings

import numpy as np

from relightviewer.errors import InputError
from relightviewer.progress import ProgressFn, report

__all__ = ["ecc_homographies", "warp_codes", "align_homography", "corner_motion"]

#: Side of the blocks matched by phase correlation, in fit-size pixels (they overlap by half;
#: smaller only on frames under 192 pixels, down to 16).
_BLOCK = 48
#: The fit runs on the exposures reduced to at most this many pixels on their long side (a
#: homography iteration costs ~0.1 us per pixel; 0.1 px there is 0.1 x the reduction in full size).
MAX_FIT_SIZE = 512


def _ranks(codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rank image (H, W) float32 in 0..1, usable mask (H, W) uint8: not clipped, not black)."""
    top = 65535 if codes.dtype == np.uint16 else 255
    grey = codes.astype(np.int32).sum(axis=2)
    counts = np.bincount(grey.ravel(), minlength=3 * top + 1)
    mid = ((np.cumsum(counts) - 0.5 * counts) / grey.size).astype(np.float32)  # mid-ranks: ties share one
    ranks = mid[grey]
    lo, hi = codes.min(axis=2), codes.max(axis=2)
    # black: below 2 % of white for 8-bit codes, 0.1 % for 16-bit ones (linear RAW data keeps ten
    # stops above that)
    usable = (lo > (0.02 if top == 255 else 0.001) * top) & (hi < 0.98 * top)
    return ranks, usable.astype(np.uint8)


def _fit_images(codes, f: float):
    """Per exposure, the (rank image, usable mask) at the fit size."""
    import cv2

    h, w = codes[0].shape[:2]
    size = (max(1, round(w * f)), max(1, round(h * f)))
    out = []
    for c in codes:
        img, mask = _ranks(c)
        if f < 1:
            img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
            mask = cv2.resize(mask, size, interpolation=cv2.INTER_NEAREST)
        out.append((img, mask))
    return out


def _both_usable(cv2, tmpl_mask, img_mask, warp):
    """Pixels of the exposure usable in it and, where the warp puts them, in the template."""
    h, w = img_mask.shape
    seen = cv2.warpPerspective(tmpl_mask, warp, (w, h), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
    return img_mask & seen


def _block_size(shape) -> int:
    return int(max(16, min(_BLOCK, min(shape) // 4)))


def _block_matches(cv2, tmpl, tmask, img, mask, start):
    """Local shifts of textured, unclipped blocks: ``(template points (N, 2), exposure points (N, 2))``.

    The exposure is first warped by ``start``; each block's shift is found by phase correlation.
    """
    h, w = tmpl.shape
    size = _block_size(tmpl.shape)
    moved = cv2.warpPerspective(img, start, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    usable = cv2.warpPerspective(mask, start, (w, h), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP) & tmask
    window = cv2.createHanningWindow((size, size), cv2.CV_32F)
    src, dst = [], []
    for y in range(0, h - size + 1, size // 2):
        for x in range(0, w - size + 1, size // 2):
            a, b = tmpl[y : y + size, x : x + size], moved[y : y + size, x : x + size]
            if usable[y : y + size, x : x + size].mean() < 0.8 or a.std() < 0.02:
                continue  # clipped, black or flat: no reliable shift
            (dx, dy), response = cv2.phaseCorrelate(a, b, window)
            if response < 0.3 or max(abs(dx), abs(dy)) > size / 4:
                continue
            centre = (x + size / 2 - 0.5, y + size / 2 - 0.5)
            src.append(centre)
            dst.append((centre[0] + dx, centre[1] + dy))
    if not src:
        return np.zeros((0, 2)), np.zeros((0, 2))
    dst = np.asarray(dst, dtype=np.float64)
    ones = np.ones((len(dst), 1))
    back = np.hstack([dst, ones]) @ start.T  # exposure pixels before the start warp
    return np.asarray(src, dtype=np.float64), back[:, :2] / back[:, 2:]


def _fit_pair(cv2, tmpl_pair, img_pair, starts, criteria) -> tuple[np.ndarray, int, int]:
    """One exposure against its neighbour: ``(warp, inlier blocks, blocks)``.

    Block shifts -> RANSAC homography (moving clouds, people and leaves are outliers) -> ECC
    refinement on the inlier blocks only.  A homography that does not explain clearly more blocks
    (1.5 x + 4) than one translation does, or not half of them, is replaced by that translation.
    """
    (tmpl, tmask), (img, mask) = tmpl_pair, img_pair
    best = None
    for start in starts:
        src, dst = _block_matches(cv2, tmpl, tmask, img, mask, start)
        if best is None or len(src) > len(best[0]):
            best = (src, dst, start)
    src, dst, start = best
    n = len(src)
    if n < 6:
        return starts[-1], 0, n  # too little to fit: the MTB translation (no motion without one)
    warp, inl = cv2.findHomography(src, dst, cv2.RANSAC, 1.0)
    if warp is None:
        return starts[-1], 0, n
    inl = inl.ravel().astype(bool)
    # model selection: one translation unless the homography explains clearly more blocks (noise and
    # moving clouds give a few blocks that a homography bends to)
    d = dst - src
    near = np.linalg.norm(d - np.median(d, axis=0), axis=1) < 1.0
    if inl.sum() < 1.5 * near.sum() + 4 or inl.sum() < 0.5 * n:
        tx, ty = d[near].mean(axis=0) if near.any() else np.median(d, axis=0)
        return np.array([[1, 0, tx], [0, 1, ty], [0, 0, 1.0]]), int(near.sum()), n
    # ECC on the inlier blocks only, half size then full (it converges slowly from a fine start),
    # kept when it stays within a pixel of the RANSAC fit there
    keep = np.zeros_like(tmask)
    half = _block_size(tmpl.shape) // 2
    for x, y in src[inl]:
        keep[int(y + 0.5) - half : int(y + 0.5) + half, int(x + 0.5) - half : int(x + 0.5) + half] = 1
    found = warp
    half_size = (max(1, tmpl.shape[1] // 2), max(1, tmpl.shape[0] // 2))
    halves = [cv2.resize(a, half_size, interpolation=cv2.INTER_AREA) for a in (tmpl, img)]
    halves += [cv2.resize(m, half_size, interpolation=cv2.INTER_NEAREST) for m in (tmask & keep, mask)]
    for (t, i, tm, m), scale in ((halves, 0.5), ((tmpl, img, tmask & keep, mask), 1.0)):
        S = np.array([[scale, 0, 0.5 * scale - 0.5], [0, scale, 0.5 * scale - 0.5], [0, 0, 1.0]])
        level = S @ found @ np.linalg.inv(S)
        try:
            _, level = cv2.findTransformECC(t, i, level.astype(np.float32), cv2.MOTION_HOMOGRAPHY, criteria,
                                            _both_usable(cv2, tm, m, level), 3)
        except cv2.error:
            break
        found = np.linalg.inv(S) @ level.astype(np.float64) @ S
    pts = np.hstack([src[inl], np.ones((inl.sum(), 1))])
    a, b = pts @ found.T, pts @ warp.T
    if np.all(np.isfinite(found)) and np.abs(a[:, :2] / a[:, 2:] - b[:, :2] / b[:, 2:]).max() < 1.0:
        warp = found
    return warp, int(inl.sum()), n


def ecc_homographies(codes, times, init_shifts=None, iterations: int = 60,
                     progress: ProgressFn | None = None) -> tuple[np.ndarray, int, list[int], list[tuple]]:
    """A homography per exposure mapping reference pixels to that exposure's pixels.

    The reference is the exposure with the median time.  Each other exposure is fitted to its
    neighbour in time towards the reference (neighbours share the most unclipped pixels) and the
    homographies are chained.  A fit matches blocks by phase correlation (from no motion and from
    the MTB translation ``init_shifts``, whichever matches more blocks), fits a homography to the
    block shifts with RANSAC and refines it by ECC on the inlier blocks.

    Parameters
    ----------
    codes : list of P (H, W, 3) uint8/uint16 arrays
    times : (P,) exposure times (only their order is used)
    init_shifts : (P, 2) ``(dy, dx)`` translations relative to the reference (as
        :func:`.align_mtb.mtb_shifts`), or None
    iterations : ECC iterations of the refinement

    Returns
    -------
    homographies : (P, 3, 3) float64, ``exposure[H · x] ≈ reference[x]`` (homogeneous pixel coords)
    reference : index of the reference exposure (its homography is the identity)
    failed : exposures with too few matching blocks (they keep the better start)
    blocks : per exposure ``(inlier blocks, matched blocks)`` (``(0, 0)`` for the reference)
    """
    import cv2

    P = len(codes)
    h, w = codes[0].shape[:2]
    f = min(1.0, MAX_FIT_SIZE / max(h, w))
    to_fit = np.array([[f, 0, 0.5 * f - 0.5], [0, f, 0.5 * f - 0.5], [0, 0, 1]])  # full -> fit pixel centres
    images = _fit_images(codes, f)
    order = [int(i) for i in np.argsort(np.asarray(times), kind="stable")]
    mid = len(order) // 2
    reference = order[mid]
    fit = np.repeat(np.eye(3)[None], P, axis=0)  # in fit-level pixels
    failed, blocks = [], [(0, 0)] * P
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, int(iterations), 1e-6)
    chain = [(order[k], order[k + 1]) for k in range(mid - 1, -1, -1)]
    chain += [(order[k], order[k - 1]) for k in range(mid + 1, P)]
    for done, (j, n) in enumerate(chain, start=1):
        starts = [np.eye(3)]
        if init_shifts is not None:
            dy, dx = (float(v) for v in np.asarray(init_shifts[j], float) - np.asarray(init_shifts[n], float))
            if dy or dx:
                starts.append(to_fit @ np.array([[1, 0, -dx], [0, 1, -dy], [0, 0, 1.0]]) @ np.linalg.inv(to_fit))
        warp, inliers, matched = _fit_pair(cv2, images[n], images[j], starts, criteria)
        if inliers == 0:
            failed.append(j)
        blocks[j] = (inliers, matched)
        fit[j] = warp @ fit[n]  # exposure j[W · x_n] ≈ n[x_n] and x_n = H_n · x_ref
        report(progress, done / max(len(chain), 1), "aligning (homography)")
    out = np.linalg.inv(to_fit)[None] @ fit @ to_fit[None]
    return out / out[:, 2:, 2:], reference, failed, blocks


def _corners(shape) -> np.ndarray:
    h, w = shape
    return np.array([[0, 0, 1], [w - 1, 0, 1], [0, h - 1, 1], [w - 1, h - 1, 1]], dtype=np.float64)


def _apply(hs, points) -> np.ndarray:
    moved = np.einsum("pij,kj->pki", np.asarray(hs, dtype=np.float64), points)
    return moved[..., :2] / moved[..., 2:]


def warp_codes(codes, homographies) -> tuple[list, tuple[int, int, int, int]]:
    """Warp every exposure into the reference frame and crop all to the rectangle they all cover.

    Returns ``(warped codes (h, w, 3) of the input dtype, box (y0, y1, x0, x1))``.
    """
    import cv2

    h, w = codes[0].shape[:2]
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    valid = np.ones((h, w), dtype=bool)
    warped = []
    for c, H in zip(codes, homographies):
        if np.allclose(H, np.eye(3)):
            warped.append(c)
            continue
        warped.append(cv2.warpPerspective(c, H, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT))
        inside = cv2.warpPerspective(np.ones((h, w), np.uint8), H, (w, h), flags=cv2.INTER_NEAREST |
                                     cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT)
        valid &= cv2.erode(inside, np.ones((3, 3), np.uint8)).astype(bool)  # no blend with the border
    y0, y1, x0, x1 = _inner_box(valid)
    return [np.ascontiguousarray(c[y0:y1, x0:x1]) for c in warped], (y0, y1, x0, x1)


def _inner_box(valid: np.ndarray) -> tuple[int, int, int, int]:
    """A large axis-aligned box inside ``valid``: trim the worst border row or column until none is invalid."""
    y0, y1, x0, x1 = 0, valid.shape[0], 0, valid.shape[1]
    bad = ~valid
    while y1 > y0 and x1 > x0:
        sub = bad[y0:y1, x0:x1]
        sides = [sub[0].mean(), sub[-1].mean(), sub[:, 0].mean(), sub[:, -1].mean()]
        worst = int(np.argmax(sides))
        if sides[worst] == 0:
            break
        if worst == 0:
            y0 += 1
        elif worst == 1:
            y1 -= 1
        elif worst == 2:
            x0 += 1
        else:
            x1 -= 1
    if y1 - y0 < 2 or x1 - x0 < 2:
        raise InputError("the exposures do not overlap after alignment")
    return y0, y1, x0, x1


def corner_motion(homographies, shape) -> np.ndarray:
    """How far each homography moves the frame's corners: ``(P,)`` largest displacement in pixels."""
    corners = _corners(shape)
    return np.linalg.norm(_apply(homographies, corners) - corners[None, :, :2], axis=2).max(axis=1)


def align_homography(stack, progress: ProgressFn | None = None, max_shift: int = 64):
    """Align a stack by homographies (reference: the exposure with the median time) and crop it.

    Returns ``(aligned stack, homographies (P, 3, 3), box (y0, y1, x0, x1))``; a fit that does not
    converge keeps its MTB translation and is reported as an :class:`~relightviewer.hdr.HdrWarning`.
    """
    from dataclasses import replace

    from relightviewer.hdr.align_mtb import mtb_shifts
    from relightviewer.hdr.times import HdrWarning

    order = np.argsort(stack.times, kind="stable")
    shifts = mtb_shifts(stack.codes, reference=int(order[len(order) // 2]), max_shift=max_shift)
    homographies, _, failed, blocks = ecc_homographies(stack.codes, stack.times, shifts, progress=progress)
    for j in failed:
        warnings.warn(f"{stack.names[j]}: too few textured, unclipped blocks match its neighbour exposure "
                      f"({blocks[j][1]}); it keeps the MTB translation, if any", HdrWarning, stacklevel=2)
    codes, box = warp_codes(stack.codes, homographies)
    return replace(stack, codes=codes), homographies, box
