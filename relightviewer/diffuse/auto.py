"""``method="auto"``: the cheapest irradiance method that is accurate enough *for this probe*.

Irradiance is smooth, so the error of every candidate can be measured cheaply on a coarse
version of the probe before the real map is made:

1. the probe is area-downsampled to a reference grid of at most ``reference_height`` rows
   (:func:`~relightviewer.diffuse.exact.latlong_patches`, exact moments) and its exact irradiance
   is summed at ``test_size × 2·test_size`` test directions;
2. candidates — SH orders 1, 2 and 4 of the full probe (one order-4 projection serves all) and
   the exact method on sources of 8, 16 and 32 rows (coarsened from the reference) — are
   evaluated at the same directions;
3. each candidate's error is ``max |E − E_ref| / mean(E_ref)`` over directions and channels,
   and its mean (times :data:`EXACT_ERROR_MARGIN` for exact candidates, whose reference is
   not much finer);
4. the cheapest candidate (by an operation-count cost model for the requested output) whose
   max error is below ``tolerance`` and mean error below ``MEAN_FRACTION × tolerance`` wins.
   When none does, the exact method on a finer source is chosen by extrapolating the errors
   of the finest measured source (error ∝ rows^−1.5, a conservative fit to the measured sun
   probes), up to the full resolution.

SH fails on probes with a sun (ringing of the truncated series, tens of percent): ``auto``
then picks the exact method on a small source, which keeps the sun's direction exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from relightviewer.diffuse.exact import (
    Patches,
    _latlong_patches,
    _probe,
    coarsen_patches,
    exact_irradiance,
    source_factor,
    uneven_latlong_patches,
)
from relightviewer.diffuse.sh import _sh_project, sh_evaluate, sh_irradiance_coeffs
from relightviewer.errors import InputError
from relightviewer.probe.layouts import latlong_directions

__all__ = [
    "AutoChoice",
    "Candidate",
    "choose_method",
    "DEFAULT_TOLERANCE",
    "EXACT_ERROR_MARGIN",
    "MEAN_FRACTION",
    "estimate_cost",
]

#: Default tolerance: max error 1 % of the mean irradiance.
DEFAULT_TOLERANCE = 0.01

_SH_ORDERS = (1, 2, 4)
_EXACT_HEIGHTS = (8, 16, 32)
# Cost model (seconds per operation on the project's reference machine; only ratios matter).
_NS_SH_PIXEL_TERM = 1.5e-9  # per probe pixel per azimuthal term (2·order + 1)
_NS_SH_EVAL = 4e-9  # per output direction per coefficient
_NS_PATCH_PIXEL = 1.5e-8  # per probe pixel, building patches
_NS_EXACT_PAIR = 3e-9  # per (output direction, source patch) pair
#: Margin on the measured error of exact candidates: their reference is itself a 64-row source
#: and the 512 test directions can miss the worst output pixel (on the shared probes the true
#: max error over a 128×64 map was up to 1.5× the measured one).
EXACT_ERROR_MARGIN = 1.5
#: A candidate must also keep its *mean* error below this fraction of the tolerance (1 % max,
#: 0.1 % mean by default).
MEAN_FRACTION = 0.1


@dataclass(frozen=True)
class Candidate:
    """One measured (or extrapolated) option."""

    method: str  # "sh" or "exact"
    order: int | None
    source_height: int | None
    error: float  # max |E − E_ref| / mean(E_ref) on the test directions
    cost_s: float  # estimated seconds for the requested output
    measured: bool = True
    mean_error: float = 0.0  # mean |E − E_ref| / mean(E_ref)

    @property
    def label(self) -> str:
        if self.method == "sh":
            return f"sh order {self.order}"
        return f"exact, source {2 * self.source_height}x{self.source_height}" if self.source_height else "exact"


@dataclass
class AutoChoice:
    """What ``auto`` chose, and why."""

    method: str
    order: int | None
    source_height: int | None
    error: float
    tolerance: float
    candidates: list[Candidate] = field(default_factory=list)
    sh_coeffs: np.ndarray | None = None  # order-4 radiance coefficients (reused when SH wins)
    patches: Patches | None = None  # the chosen exact source, when already built

    def describe(self) -> str:
        """One line for the CLI / GUI: the choice, its estimated error and the rejected options."""
        chosen = Candidate(self.method, self.order, self.source_height, self.error, 0.0).label
        rejected = ", ".join(f"{c.label} {100 * c.error:.2g} %" for c in self.candidates
                             if not _passes(c, self.tolerance))
        text = (
            f"auto chose {chosen}: estimated max error {100 * self.error:.2g} % of the mean irradiance "
            f"(tolerance {100 * self.tolerance:.2g} %)"
        )
        return text + (f"; too inaccurate here: {rejected}" if rejected else "")


def estimate_cost(method: str, probe_shape: tuple[int, int], n_out: int, order: int | None = None,
                  source_height: int | None = None) -> float:
    """Estimated seconds of one method for ``n_out`` output directions (cost model above)."""
    height, width = probe_shape
    if method == "sh":
        return _NS_SH_PIXEL_TERM * height * width * (2 * order + 1) + _NS_SH_EVAL * n_out * (order + 1) ** 2
    f = source_factor(height, width, source_height)
    n_src = (height // f) * (width // f)
    return _NS_PATCH_PIXEL * height * width + _NS_EXACT_PAIR * n_out * n_src


def _errors(e: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """``(max, mean)`` of ``|e − ref| / mean(ref)`` over directions and live channels."""
    mean = ref.mean(axis=0)
    live = mean > 0
    if not np.any(live):
        bad = float(np.inf) if e.size and np.abs(e).max() > 0 else 0.0
        return bad, bad
    rel = np.abs(e - ref)[:, live] / mean[live]
    return float(rel.max()), float(rel.mean())


def _passes(c: Candidate, tolerance: float) -> bool:
    return c.error <= tolerance and c.mean_error <= MEAN_FRACTION * tolerance


def choose_method(
    latlong: np.ndarray,
    tolerance: float = DEFAULT_TOLERANCE,
    *,
    n_out: int = 64 * 128,
    reference_height: int = 64,
    test_size: int = 16,
) -> AutoChoice:
    """Measure the candidates on a coarse version of ``latlong`` and pick the cheapest good one.

    Parameters
    ----------
    latlong : (H, W, 3) array_like
        Radiance.
    tolerance : float
        Largest acceptable ``max |E − E_exact| / mean(E_exact)`` (default 0.01 = 1 %).
    n_out : int
        Number of output directions the caller will evaluate (drives the cost model).
    reference_height : int
        Rows of the coarse reference on which errors are measured.
    test_size : int
        Test directions: a ``test_size × 2·test_size`` lat-long grid.

    Returns
    -------
    AutoChoice
    """
    return _choose_method(_probe(latlong), tolerance, n_out=n_out, reference_height=reference_height,
                          test_size=test_size)


def _choose_method(arr: np.ndarray, tolerance: float = DEFAULT_TOLERANCE, *, n_out: int = 64 * 128,
                   reference_height: int = 64, test_size: int = 16) -> AutoChoice:
    """:func:`choose_method` on a checked probe ``arr`` (no validation of the array)."""
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise InputError(f"auto tolerance must be a positive number, not {tolerance!r}")
    ref = _latlong_patches(arr, reference_height)
    height, width = arr.shape[:2]
    if height >= reference_height and all(source_factor(ref.height, ref.width, h) <= 1 for h in _EXACT_HEIGHTS):
        # no integer box factor reaches the candidates' heights (e.g. 2896 = 16·181 rows): the
        # reference on a grid of nearly equal whole-pixel groups instead, exact all the same
        step = max(1, reference_height // min(_EXACT_HEIGHTS))  # the coarsest candidate divides both sides
        wc = min(width, max(step, int(round(width * reference_height / height / step)) * step))
        ref = uneven_latlong_patches(arr, reference_height, wc)
    return _choose(ref, _sh_project(arr, max(_SH_ORDERS)), arr.shape[:2], tolerance, n_out=n_out,
                   test_size=test_size)


def _choose(ref: Patches, lc: np.ndarray, shape: tuple[int, int], tolerance: float, *, n_out: int,
            test_size: int = 16) -> AutoChoice:
    """The measurement of :func:`choose_method` on a coarse reference ``ref`` and the order-4
    radiance coefficients ``lc`` of a probe whose (lat-long equivalent) size is ``shape``.

    Shared by lat-long probes and the other layouts (:mod:`.sources`).
    """
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise InputError(f"auto tolerance must be a positive number, not {tolerance!r}")
    height, width = shape
    grid = latlong_directions(test_size)  # a grid: exact_irradiance then skips far tile pairs
    dirs = grid.reshape(-1, 3)
    e_ref = exact_irradiance(None, grid, patches=ref).reshape(-1, 3)
    candidates: list[Candidate] = []
    for order in _SH_ORDERS:
        k = (order + 1) ** 2
        e = np.maximum(sh_evaluate(sh_irradiance_coeffs(lc[:k]), dirs), 0.0)
        worst, mean = _errors(e, e_ref)
        candidates.append(Candidate("sh", order, None, worst, estimate_cost("sh", (height, width), n_out, order=order),
                                    mean_error=mean))
    coarse: dict[int, Patches] = {}
    for h in _EXACT_HEIGHTS:
        f = source_factor(ref.height, ref.width, h)
        if f <= 1 or ref.height // f >= height:
            continue
        p = coarsen_patches(ref, f)
        coarse[p.height] = p
        e = exact_irradiance(None, grid, patches=p).reshape(-1, 3)
        worst, mean = _errors(e, e_ref)
        candidates.append(
            Candidate("exact", None, p.height, EXACT_ERROR_MARGIN * worst,
                      estimate_cost("exact", (height, width), n_out, source_height=p.height),
                      mean_error=EXACT_ERROR_MARGIN * mean)
        )
    passing = sorted((c for c in candidates if _passes(c, tolerance)), key=lambda c: c.cost_s)
    if passing:
        best = passing[0]
    else:
        exact_measured = [c for c in candidates if c.method == "exact"]
        best = None
        if exact_measured:
            finest = max(exact_measured, key=lambda c: c.source_height)
            h = finest.source_height * 2
            while h < height:
                scale = (finest.source_height / h) ** 1.5
                guess = Candidate("exact", None, h, finest.error * scale,
                                  estimate_cost("exact", (height, width), n_out, source_height=h), measured=False,
                                  mean_error=finest.mean_error * scale)
                if _passes(guess, tolerance):
                    best = guess
                    break
                h *= 2
        if best is None:
            best = Candidate("exact", None, None, 0.0, estimate_cost("exact", (height, width), n_out), measured=False)
        candidates.append(best)
    patches = coarse.get(best.source_height) if best.method == "exact" else None
    if patches is None and best.method == "exact" and best.source_height == ref.height:
        patches = ref
    return AutoChoice(best.method, best.order, best.source_height, best.error, tolerance, candidates, lc, patches)
