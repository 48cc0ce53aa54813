"""The vectorised, chunked lookup-table merge shared by every HDR method.

Both Debevec & Malik's log-domain merge ``ln E = Σ_j w(Z_j)(g(Z_j) − ln Δt_j) / Σ_j w(Z_j)`` and
Robertson et al.'s linear merge ``E = Σ_j w(Z_j) Δt_j I(Z_j) / Σ_j w(Z_j) Δt_j²`` are ratios of two
sums of per-exposure functions of the code.  Each function is tabulated once per exposure (a
``(codes, 3)`` table), the table pair is packed as one complex64 table (numerator real,
denominator imaginary, one table per channel) so one ``np.take`` per exposure and channel gathers
both straight from the uint8/uint16 codes, and the image is processed in
row chunks so the working memory stays at a few copies of one chunk.  When a core is idle
(:func:`relightviewer.cores.idle_cores`, the rule of the decode prefetch) and there are two
chunks or more, a second thread merges the second half of the chunks (numpy releases the GIL in
the gathers and ufuncs); every chunk is computed the same way in either thread, so the result is
bit-identical to the one-thread merge.

Pixels whose weight is zero in every exposure (a channel clipped white in the shortest exposure,
or clipped black in the longest) take the value of the shortest (white) or longest (black)
exposure: a bound, finite, never NaN, 0 or inf.  They are counted per pixel (any channel).

Deghosting (``deghost=STOPS``, after Grosch 2006's reference-image rejection): something that
moved between exposures (people, leaves, cars) makes an exposure's own radiance estimate
``num_j / den_j`` disagree with the others.  The middle exposure in time is the reference; at
each pixel an exposure whose estimate differs from the reference's by more than ``STOPS`` (mean
log radiance over the channels both read at mid-tone codes, :data:`_COMPARABLE_MARGIN`) is left
out of the sum, so the moving object appears as the reference saw it, or not at all.  A pixel where
the reference has no weight (clipped there) is merged as usual.  Those pixels are counted.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from relightviewer.cores import idle_cores as _idle_cores
from relightviewer.progress import ProgressFn, report

__all__ = ["lut_merge", "MergeCounts", "DEFAULT_CHUNK_PIXELS", "THREAD_CHUNK_FACTOR"]

#: Pixels per row chunk (working set of a chunk stays in the CPU caches).
DEFAULT_CHUNK_PIXELS = 1 << 14
#: Chunks are this many times larger when two threads merge (8 x 1024x384: 16k-pixel chunks made
#: two threads 1.2x faster than one, 64k-pixel chunks 1.5x; one thread is as fast with either).
THREAD_CHUNK_FACTOR = 4


@dataclass
class MergeCounts:
    """Pixels (any channel) with zero weight in every exposure; pixels where deghosting left an
    exposure out."""

    saturated: int = 0
    black: int = 0
    pixels: int = 0
    ghosted: int = 0


def lut_merge(
    codes,
    num_luts: np.ndarray,
    den_luts: np.ndarray,
    fallback_short: np.ndarray,
    fallback_long: np.ndarray,
    times: np.ndarray,
    log_domain: bool,
    top_code: int,
    chunk_pixels: int = DEFAULT_CHUNK_PIXELS,
    progress: ProgressFn | None = None,
    deghost: float | None = None,
) -> tuple[np.ndarray, MergeCounts]:
    """Merge a stack with per-exposure tables.

    Parameters
    ----------
    codes : list of P (H, W, 3) uint8/uint16 arrays (the table index)
    num_luts : (P, N, 3) numerator tables
    den_luts : (P, N, 3) or (N, 3) denominator tables (weights ≥ 0)
    fallback_short, fallback_long : (N, 3) tables of the result (log or linear, like the ratio) for
        pixels clipped white (read in the shortest exposure) or black (read in the longest)
    times : (P,) seconds, to find the shortest and longest exposure
    log_domain : bool
        True: the ratio is ``ln E`` and the result is ``exp`` of it.
    top_code : int
        The white-clip code (255 or 65535).
    chunk_pixels : int
        Pixels per row chunk (:data:`THREAD_CHUNK_FACTOR` times more when two threads merge).
    deghost : float, optional
        Stops an exposure's estimate may differ from the reference's before it is left out
        (see the module docstring); None: no deghosting.

    Returns
    -------
    radiance : (H, W, 3) float32
    counts : MergeCounts
    """
    P = len(codes)
    H, W = codes[0].shape[:2]
    den_luts = np.broadcast_to(den_luts, num_luts.shape)
    # (P, 3, n) complex64: one gather per exposure and channel fetches numerator and denominator
    tables = np.ascontiguousarray((num_luts + 1j * den_luts).astype(np.complex64).transpose(0, 2, 1))
    fb_s = np.ascontiguousarray(np.asarray(fallback_short, dtype=np.float32).T)
    fb_l = np.ascontiguousarray(np.asarray(fallback_long, dtype=np.float32).T)
    t = np.asarray(times)
    short, long_ = int(np.argmin(t)), int(np.argmax(t))
    rows = max(1, int(chunk_pixels) // max(W, 1))
    out = np.empty((H, W, 3), dtype=np.float32)
    counts = MergeCounts(pixels=H * W)
    ref = threshold = None
    if deghost is not None:
        ref = int(np.argsort(t, kind="stable")[(P - 1) // 2])
        threshold = float(deghost) * np.log(2.0)
    threaded = H >= 2 * rows and _idle_cores() >= 1  # two chunks or more, and a core to spare
    if threaded:  # larger chunks: fewer numpy calls, so fewer hand-offs of the GIL between the threads
        rows = min(rows * THREAD_CHUNK_FACTOR, (H + 1) // 2)
    chunks = [(r0, min(H, r0 + rows)) for r0 in range(0, H, rows)]

    def merge_chunks(todo, done):
        """Merge the row chunks ``todo`` into ``out``; returns (saturated, black, ghosted) and
        appends each chunk's rows to ``done`` as it finishes."""
        acc = np.empty((3, rows, W), dtype=np.complex64)
        sums = [0, 0, 0]
        for r0, r1 in todo:
            if stop:  # the other thread failed or was cancelled
                break
            for k, v in enumerate(_merge_chunk(codes, tables, fb_s, fb_l, r0, r1, acc[:, : r1 - r0], out[r0:r1],
                                               short, long_, log_domain, top_code, ref, threshold)):
                sums[k] += v
            done.append(r1 - r0)
            if progress is not None and threading.current_thread() is main:
                report(progress, sum(done) / H, "merging")
        return sums

    main = threading.current_thread()
    done: list[int] = []
    stop: list[bool] = []
    split = len(chunks) // 2 if threaded else 0
    if split:  # the second half of the rows in a second thread (numpy releases the GIL)
        result: list = []

        def work():
            try:
                result.append(merge_chunks(chunks[split:], done))
            except BaseException as exc:  # re-raised in the caller's thread
                stop.append(True)
                result.append(exc)

        worker = threading.Thread(target=work, name="hdr-merge", daemon=True)
        worker.start()
        try:
            sums = merge_chunks(chunks[:split], done)
        except BaseException:
            stop.append(True)
            raise
        finally:
            worker.join()
        if isinstance(result[0], BaseException):
            raise result[0]
        sums = [a + b for a, b in zip(sums, result[0])]
    else:
        sums = merge_chunks(chunks, done)
    counts.saturated, counts.black, counts.ghosted = sums
    if split:
        report(progress, 1.0, "merging")
    return out, counts


def _merge_chunk(codes, tables, fb_s, fb_l, r0: int, r1: int, a: np.ndarray, res: np.ndarray, short: int,
                 long_: int, log_domain: bool, top_code: int, ref, threshold) -> tuple[int, int, int]:
    """Rows ``r0:r1`` of :func:`lut_merge` into ``res`` (``a``: a ``(3, r1 − r0, W)`` complex64
    scratch); returns the chunk's (saturated, black, ghosted) pixel counts."""
    ghosted = saturated = black = 0
    if ref is not None:
        ghosted = _deghosted_sums(codes, tables, r0, r1, ref, threshold, log_domain, top_code, a)
    else:
        for j in range(len(codes)):
            c = codes[j][r0:r1]
            for ch in range(3):
                if j == 0:
                    np.take(tables[0, ch], c[..., ch], out=a[ch])
                else:
                    a[ch] += np.take(tables[j, ch], c[..., ch])
    any_sat = None
    for ch in range(3):
        num, den = a[ch].real, a[ch].imag
        ok = den > 0
        np.divide(num, den, out=res[..., ch], where=ok)
        if not ok.all():
            bad = ~ok
            cs = codes[short][r0:r1, :, ch]
            sat = bad & (cs >= top_code)
            blk = bad & ~sat
            rc = res[..., ch]
            rc[sat] = fb_s[ch][cs[sat]]
            rc[blk] = fb_l[ch][codes[long_][r0:r1, :, ch][blk]]
            if any_sat is None:
                any_sat = np.zeros(sat.shape, dtype=bool)
                any_blk = np.zeros(sat.shape, dtype=bool)
            any_sat |= sat
            any_blk |= blk
    if any_sat is not None:
        saturated = int(np.count_nonzero(any_sat))
        black = int(np.count_nonzero(any_blk & ~any_sat))
    if log_domain:
        np.exp(res, out=res)
    return saturated, black, ghosted


#: An exposure's estimate is compared only at codes within this share of the range from either
#: end (e.g. 13..242 of 8 bits): near the toe and shoulder the recovered curve and the noise put
#: estimates stops apart without anything moving.  (Weights cannot tell: the noise weights give
#: mid-tones 1 % of the highlights' weight.)
_COMPARABLE_MARGIN = 0.05


def _log_estimate(v: np.ndarray, codes: np.ndarray, top_code: int, log_domain: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(ln E, comparable)`` of one exposure's gathered ``num + i·den`` per channel ``(3, r, W)``
    and its codes ``(r, W, 3)``."""
    den = v.imag
    lo, hi = _COMPARABLE_MARGIN * top_code, (1.0 - _COMPARABLE_MARGIN) * top_code
    c = np.moveaxis(codes, -1, 0)
    comparable = (den > 0) & (c >= lo) & (c <= hi)
    ratio = np.divide(v.real, den, out=np.zeros(den.shape, np.float32), where=den > 0)
    if not log_domain:
        comparable &= ratio > 0
        ratio = np.log(np.maximum(ratio, np.float32(1e-30)))
    return ratio, comparable


def _deghosted_sums(codes, tables, r0: int, r1: int, ref: int, threshold: float, log_domain: bool,
                    top_code: int, out: np.ndarray) -> int:
    """The merge sums of rows ``r0:r1`` into ``out (3, r, W)`` without the exposures that disagree
    with exposure ``ref`` by more than ``threshold`` (natural log units, mean over the channels
    both expose in their mid-tones); a channel the reference does not see is kept.  Returns the
    pixels where an exposure was left out."""
    P = len(codes)
    gathered = np.empty((P,) + out.shape, dtype=np.complex64)
    for j in range(P):
        c = codes[j][r0:r1]
        for ch in range(3):
            np.take(tables[j, ch], c[..., ch], out=gathered[j, ch])
    ref_log, ref_ok = _log_estimate(gathered[ref], codes[ref][r0:r1], top_code, log_domain)
    ref_sees = gathered[ref].imag > 0
    out[...] = gathered[ref]
    ghosted = np.zeros(out.shape[1:], dtype=bool)
    for j in range(P):
        if j == ref:
            continue
        lj, ok = _log_estimate(gathered[j], codes[j][r0:r1], top_code, log_domain)
        both = ok & ref_ok
        n = both.sum(axis=0)
        diff = np.where(both, lj - ref_log, 0.0).sum(axis=0) / np.maximum(n, 1)
        ghost = (n > 0) & (np.abs(diff) > threshold)
        ghosted |= ghost
        out += np.where(ghost[None] & ref_sees, np.complex64(0), gathered[j])
    return int(np.count_nonzero(ghosted))
