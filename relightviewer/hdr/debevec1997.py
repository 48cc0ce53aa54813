"""Debevec & Malik 1997: response recovery by sparse least squares, and the weighted log merge.

For samples ``i`` seen in exposures ``j`` with codes ``Z_ij`` the unknowns are the log response
``g(z)`` (one per code) and the log irradiances ``x_i = ln E_i``; the objective is

    Σ_ij [w(Z_ij) (g(Z_ij) − x_i − ln Δt_j)]²  +  λ'² Σ_z [w(z) g''(z)]²,   g(z_mid) = 0,

with the hat weighting ``w``.  The paper solves it with a dense SVD of a
``(N·P + n) × (n + N)`` matrix, which limits it to ~50 samples.  The system is sparse (each data
row touches one ``g`` and one ``x``), and so are its normal equations; their ``x`` block is
diagonal, so the ``N`` irradiance unknowns are eliminated exactly, accumulating the ``n × n``
symmetric positive definite Schur complement straight from the sparse structure (``bincount``
over the ``N·P²`` code pairs) and solving it by Cholesky (``numpy.linalg``).  The cost is
``O(N·P² + n³)``: 10⁵ samples cost milliseconds.
``solver="spsolve"`` (SuperLU on the full sparse normal equations) and ``solver="lsqr"``
(iterative, on the sparse design matrix itself) solve the same problem and serve as references;
only they import scipy.

A 256×256 factorisation takes ~0.5 ms on one core but 0.1–2 s through OpenBLAS's thread pool
(its start, and its spinning threads on a busy machine), so the default solver runs with BLAS
limited to one thread (:func:`single_threaded_blas`, threadpoolctl) for systems of up to
:data:`SINGLE_THREAD_MAX_CODES` codes.

``λ' = λ · sqrt(mean data weight per code)``, so the smoothness ``λ`` has the same effect for 50
or 50,000 samples.  It does not have the same effect for every bracket: the data tie codes of one
pixel that lie ``Δ`` stops apart, and the wider the spacing, the freer the curve's shape between
them (on 5 × 2 EV film-like S-curves λ = 10 left the merge at 2–3× the true-curve floor).  The
default ``smoothness="auto"`` is :func:`auto_smoothness`, ``λ = 45 · Δ^1.6`` with ``Δ`` the
bracket's mean spacing in stops (λ 45 at 1 EV, 136 at 2 EV, 261 at 3 EV; the shape fitted on λ
sweeps of logistic and gamma curves on one probe, the factor on four, with the reweighted solve
below; checked on held-out probes, a second noise seed and held-out families in benchmarks/hdr.md).
Cross-validation on held-out samples was tried and does not work here: the held-out data residual
always prefers the smallest λ, while the radiance error is lowest at 3–10× larger λ.

**What the data cannot see.**  When every exposure ratio is a power of one ratio ``r`` (any
bracket with equal steps), ``g`` and ``g + p∘g`` fit the data equally well for every ``p``
periodic with period ``ln r`` in ln exposure: each pixel's estimates all shift by the same
``p(ln E + ln Δt₀)``, absorbed by its ``x_i`` (Grossberg & Nayar 2003 [2]_).  That part of the
curve is chosen by the prior alone, so neither λ nor more samples change it, and the merged
radiance inherits the ripple.  Debevec's prior ``g'' = 0`` puts one into a curve with strong
curvature (a film-like S-curve: ±0.7 % in ln g at 5 × 2 EV, 1.3× the true curve's merge error;
1.4× at 3 × 3 EV).  The default ``centre="parametric"`` penalises ``w (g − g_θ)''`` instead, ``g_θ``
the best fit to the same data of a 4-parameter shape (:func:`parametric_centre`: a line and two
log terms for the toe and the shoulder), too stiff to carry a ripple of the bracket's period; the
non-parametric ``g`` still follows the data everywhere they see it.  It costs a batch of 4 × 4
solves over a 25 × 25 grid of the log terms' offsets (~2–3 ms per channel), no extra
factorisation.  It applies to brackets spaced at least :data:`CENTRE_MIN_SPACING` stops: at 1 EV
the ripple's period is short and the data pin it.

References
----------
.. [1] P. E. Debevec and J. Malik, "Recovering High Dynamic Range Radiance Maps from
   Photographs", Proc. SIGGRAPH 1997, pp. 369–378 (eqs. 3–6 and the gsolve listing).
.. [2] M. D. Grossberg and S. K. Nayar, "Determining the Camera Response from Images: What Is
   Knowable?", IEEE TPAMI 25(11), 2003, pp. 1455–1467 (the ambiguity of constant exposure ratios).
"""

from __future__ import annotations

import contextlib
import functools

import numpy as np

from relightviewer.cores import single_threaded_blas
from relightviewer.errors import InputError
from relightviewer.hdr.weights import get_weights, noise_weights

__all__ = ["solve_response_debevec", "debevec_merge_luts", "single_threaded_blas", "auto_smoothness", "SOLVERS",
           "DEFAULT_SMOOTHNESS", "SINGLE_THREAD_MAX_CODES", "REWEIGHT_POWER", "REWEIGHT_MAX_CODES",
           "REWEIGHT_MIN_SPACING", "bracket_spacing",
           "parametric_centre", "CENTRES", "DEFAULT_CENTRE", "CENTRE_MAX_CODES", "CENTRE_MIN_SPACING"]

SOLVERS = ("schur", "spsolve", "lsqr")

#: Default smoothness: ``"auto"``, λ from the bracket's spacing (:func:`auto_smoothness`).
DEFAULT_SMOOTHNESS = "auto"

#: Smoothness centres of :func:`solve_response_debevec`; the default.
CENTRES = ("parametric", "zero")
DEFAULT_CENTRE = "parametric"
#: The parametric centre applies to fits of up to this many codes (8-bit input; binned 16-bit data
#: are usually linear, and the grid search costs O(n²) per channel).
CENTRE_MAX_CODES = 256
#: ... and to brackets spaced at least this many stops (mean).  At 1 EV the data pin the ripple
#: (period 1 stop) well: there the centre gained 5–10 % on the S-curve families (10 × 1 EV
#: 1.04–1.10× → 1.00× the floor) but cost 1–1.5 % on the shipped s-curve stacks (venice_sunset
#: 1.073 → 1.085× the floor, empty_warehouse_01 1.054 → 1.069×) and 0.4–0.7 % on gamma, from the
#: toe codes 1–10 where read noise and the clip at code 0 bias the data (benchmarks/hdr.md).
CENTRE_MIN_SPACING = 1.5
#: Offsets ``c`` of the two log terms tried by :func:`parametric_centre` (log-spaced, in units of
#: the code range): 1e-3 puts a pole just outside the range (a gamma curve's ``ln z``), 4 makes
#: the term almost linear (no toe or shoulder).
CENTRE_OFFSETS = np.exp(np.linspace(np.log(1e-3), np.log(4.0), 25))


#: ``λ = AUTO_LAMBDA_1EV · Δ^AUTO_LAMBDA_POWER`` for a bracket spaced ``Δ`` stops (see the module docstring).
AUTO_LAMBDA_1EV, AUTO_LAMBDA_POWER = 45.0, 1.6


def auto_smoothness(log_times) -> float:
    """The default λ for a bracket: ``45 · Δ^1.6``, ``Δ`` the mean spacing of its distinct exposure
    times in stops (clamped to 0.25–4 stops; one distinct time gives the 1-stop value).

    >>> round(float(auto_smoothness(np.log([1.0, 4.0, 16.0]))), 1)
    136.4
    """
    d = min(max(bracket_spacing(log_times), 0.25), 4.0)
    return AUTO_LAMBDA_1EV * d**AUTO_LAMBDA_POWER


def bracket_spacing(log_times) -> float:
    """Mean spacing of the distinct exposure times in stops (1 for a single distinct time)."""
    lt = np.sort(np.round(np.asarray(log_times, dtype=np.float64).reshape(-1), 9))
    # the distinct values (np.unique's result; np.unique itself imports numpy.ma, 9-27 ms)
    lt = lt[np.r_[True, lt[1:] != lt[:-1]]]
    return float(np.mean(np.diff(lt))) / np.log(2.0) if lt.size > 1 else 1.0


#: Stops by which a bracket's mean spacing may fall short of :data:`REWEIGHT_MIN_SPACING` and
#: :data:`CENTRE_MIN_SPACING` and still count: a 1.5-stop bracket's times give 1.4999999998 or
#: 1.5000000002 stops depending on rounding (studio_small_03's and kiara_1_dawn's synthetic 4 × 1.5 EV
#: stacks were solved once, without the centre), and EXIF's nominal times put 1.5 stops at 1.47
#: (1/250 → 1/90 s).
SPACING_TOLERANCE = 0.05

#: Dense solves of up to this many codes run with BLAS on one thread (larger ones may use the pool).
SINGLE_THREAD_MAX_CODES = 2048

_SECOND_DIFFERENCE = (1.0, -2.0, 1.0)

def _second_difference(n: int):
    """The ``(n − 2) × n`` second-difference operator (sparse; the reference solvers only)."""
    import scipy.sparse as sp

    rows = np.repeat(np.arange(n - 2), 3)
    cols = (np.arange(n - 2)[:, None] + np.arange(3)[None, :]).ravel()
    vals = np.tile(_SECOND_DIFFERENCE, n - 2)
    return sp.csr_matrix((vals, (rows, cols)), shape=(n - 2, n))


def _smoothness_matrix(v: np.ndarray, n: int) -> np.ndarray:
    """``K = Lᵀ diag(v) L`` (``L`` the second difference, ``v`` of length ``n − 2``): the
    pentadiagonal ``n × n`` matrix of ``Σ_z v_z g''(z)²``, built entry by entry (no matrix product)."""
    K = np.zeros((n, n))
    r = np.arange(n - 2)
    for a, ca in enumerate(_SECOND_DIFFERENCE):
        for b, cb in enumerate(_SECOND_DIFFERENCE):
            K[r + a, r + b] += ca * cb * v  # each (r+a, r+b) pair occurs once per a, b
    return K


def solve_response_debevec(
    samples: np.ndarray,
    log_times: np.ndarray,
    n_codes: int = 256,
    smoothness: float = DEFAULT_SMOOTHNESS,
    weights="hat",
    solver: str = "schur",
    anchor: int | None = None,
    monotone: bool = False,
    reweight: bool = True,
    centre: str = DEFAULT_CENTRE,
) -> tuple[np.ndarray, dict]:
    """Solve for the log response of each channel.

    Parameters
    ----------
    samples : (N, P, 3) integer codes in ``[0, n_codes)``
        The codes of N sampled pixels in P exposures.
    log_times : (P,) float64
        ``ln Δt_j``.
    n_codes : int
        Size of the code range (256, or the bin count for 16-bit input).
    smoothness : float or "auto"
        λ ≥ 0, scale-free (see the module docstring); ``"auto"``: :func:`auto_smoothness`.
    weights : str or (n_codes,) array
        Hat by default.
    solver : {"schur", "spsolve", "lsqr"}
    anchor : int
        Code with ``g = 0`` (default ``n_codes // 2``), the neutral colour balance.
    monotone : bool
        If a channel's ``g`` is not strictly increasing, double its λ (up to 5 times) and solve
        again (only the Cholesky factorisation is repeated).
    reweight : bool
        For up to :data:`REWEIGHT_MAX_CODES` codes and brackets spaced at least
        :data:`REWEIGHT_MIN_SPACING` stops, solve twice (the first time on every
        :data:`REWEIGHT_FIRST_STRIDE`-th sample): the second time each channel's data rows are weighted by
        ``(σ⁻²(z))^(1/2)`` (the merge's noise weights, :func:`~relightviewer.hdr.weights.noise_weights`,
        estimated with the first curve), so rows ``W² ∝ 1/σ²``; the smoothness keeps ``weights``.
        The hat trusts mid codes that a film-like S-curve makes noisy in ln exposure and all but
        ignores its clean shoulder (measured: benchmarks/hdr.md, curve families).
    centre : {"parametric", "zero"}
        What the smoothness term pulls ``g`` towards.  ``"zero"``: Debevec's ``g'' = 0``.
        ``"parametric"`` (default; for up to :data:`CENTRE_MAX_CODES` codes and brackets spaced at
        least :data:`CENTRE_MIN_SPACING` stops, else ``"zero"``): the best fit of the
        4-parameter shape :func:`parametric_centre` to the same data, i.e. the penalty is on
        ``[w (g − g_θ)'']²``.  The data cannot tell ``g`` from ``g + p(g)`` for any ``p`` periodic
        with the bracket's spacing (all exposure ratios are powers of one ratio), so the prior alone
        picks that part of the curve; a stiff shape fitted to the data has almost none of it, where
        ``g'' = 0`` bends an S-curve into a ripple of that period (see the module docstring).

    Returns
    -------
    g : (n_codes, 3) float64
    info : dict with ``samples_used`` (3,), ``residual_rms`` (3,) (weighted data residual, ln units),
        ``smoothness`` (3,) (λ used), ``smoothness_raised`` (3,) (doublings) and ``centre`` (3,)
        (``"parametric"`` or ``"zero"``, per channel)
    """
    samples = np.asarray(samples)
    if samples.ndim != 3 or samples.shape[2] != 3:
        raise InputError(f"samples must be (N, P, 3), got {samples.shape}")
    if solver not in SOLVERS:
        raise InputError(f"unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    if isinstance(smoothness, str):
        if smoothness != "auto":
            raise InputError(f"smoothness must be a non-negative number or 'auto', got {smoothness!r}")
        smoothness = auto_smoothness(log_times)
    if not np.isfinite(smoothness) or smoothness < 0:
        raise InputError(f"smoothness must be a non-negative number, got {smoothness}")
    if centre not in CENTRES:
        raise InputError(f"unknown smoothness centre {centre!r}; choose one of {', '.join(CENTRES)}")
    n = int(n_codes)
    lt = np.asarray(log_times, dtype=np.float64).reshape(-1)
    if lt.size != samples.shape[1]:
        raise InputError(f"{lt.size} exposure times for {samples.shape[1]} exposures")
    if samples.size and (samples.min() < 0 or samples.max() >= n):
        raise InputError(f"sample codes must lie in [0, {n}), got {samples.min()}..{samples.max()}")
    w = get_weights(weights, n)
    anchor = n // 2 if anchor is None else int(anchor)
    if solver == "schur":
        K = _smoothness_matrix(w[1:-1] ** 2, n)  # Σ_z [w(z) g''(z)]² = gᵀ K g
        limit = single_threaded_blas() if n <= SINGLE_THREAD_MAX_CODES else contextlib.nullcontext()
    else:
        L = _second_difference(n)
        limit = contextlib.nullcontext()
    op = K if solver == "schur" else L
    spacing = bracket_spacing(lt) + SPACING_TOLERANCE
    reweight = bool(reweight and n <= REWEIGHT_MAX_CODES and spacing >= REWEIGHT_MIN_SPACING)
    centred = centre == "parametric" and n <= CENTRE_MAX_CODES and spacing >= CENTRE_MIN_SPACING
    with limit:
        if reweight:  # a first curve for the noise estimate only (not made monotone)
            stride = REWEIGHT_FIRST_STRIDE if samples.shape[0] >= 1024 * REWEIGHT_FIRST_STRIDE else 1
            first = samples[::stride]
            g, _ = _solve_channels(first, lt, n, w, anchor, solver, smoothness, False, op)
            data_w = noise_weights(first, g, lt) ** REWEIGHT_POWER
            data_w /= np.maximum(data_w.max(axis=0), 1e-300)
        else:
            data_w = None
        g, info = _solve_channels(samples, lt, n, w, anchor, solver, smoothness, monotone, op, data_w, centred)
    info["reweighted"] = reweight
    return g, info


#: Power of the noise weights ``1/σ²`` that weights the data rows of the second solve: ½, the textbook
#: ``W² = 1/σ²``, since the noise estimate is bounded by the camera model
#: (:func:`~relightviewer.hdr.weights.camera_model_variance`).  With the leave-one-out estimate alone
#: ¼ (``W² ∝ 1/σ``) had measured best of 0.2, 0.25, 0.33 and 0.5 on 5 × 2 and 3 × 2 EV S-curves (½
#: was worse than the hat); with the bounded estimate ½ kept five 3 × 3 EV stacks within 1.3× of the
#: (lower) true-curve floor where ¼ and ⅛ left one or two at 1.3–2.0× (benchmarks/hdr.md).
REWEIGHT_POWER = 0.5
#: The first solve of ``reweight`` uses every n-th sample (its curve only feeds the noise estimate)
#: when that leaves at least 1024 (4: the same errors as 2 and 1 on the S-curve families).
REWEIGHT_FIRST_STRIDE = 4
#: ``reweight`` applies to fits of up to this many codes (8-bit input; binned 16-bit fits of 1024
#: codes would pay two 1024² factorisations, and their data are usually linear anyway).
REWEIGHT_MAX_CODES = 256
#: ``reweight`` applies to brackets spaced at least this many stops (mean): at 1 EV it gained ≤ 5 %
#: of the error (10 × 1 EV S-curves: 1.00–1.02× the floor against 1.02–1.10×) for 15–60 % of the
#: merge's CPU time (taipei, 10 × 1 EV: 131 ms against 81 ms in-process); at 2 EV it gains 10–30 %.
REWEIGHT_MIN_SPACING = 1.5


def parametric_centre(S: np.ndarray, rhs: np.ndarray, offsets: np.ndarray = CENTRE_OFFSETS) -> np.ndarray | None:
    """The best fit to the data of the shape ``g(z) = a + b·t + c·ln(y + c₁) + d·ln(1 + c₂ − y)``
    (``y = z/(n−1)``, ``t = 2y − 1``; ``c₁, c₂`` from ``offsets``, a, b, c, d by least squares).

    ``S, rhs`` are one channel's reduced normal equations (:func:`_schur_system`: the data term is
    ``gᵀ S g − 2 rhsᵀ g`` plus a constant once the irradiances are eliminated), so each candidate
    costs a 4 × 4 solve: the Gram matrix of the 2 + 2·len(offsets) columns is formed once.  The two
    log terms give a toe and a shoulder of any steepness (a logistic in ln exposure is exactly
    ``ln(y + c₁) − ln(1 + c₂ − y)``; a power law ``ln y``; a nearly linear term, neither), few
    enough parameters that no ripple with the bracket's period fits (those are what the data
    cannot see).  Only candidates that rise strictly over codes ``1 … n−2`` count (a response is
    monotone; where data are scarce a falling log term near an end would pull the curve down, and
    the monotone retry of the solve, doubling λ, would pull harder).  The two end codes (clipped,
    no data) are extrapolated linearly, so the solve keeps Debevec's values there (a log pole just
    outside the range would otherwise pull ``g(0)``, the bound given to pixels black in every
    exposure, stops down).  Returns ``(n,) float64``, or None when no candidate rises (the caller
    then uses ``g'' = 0``).
    """
    cols, idx = _centre_basis(S.shape[0], tuple(offsets))
    G = cols.T @ (S @ cols)
    r = cols.T @ rhs
    M = G[idx[:, :, None], idx[:, None, :]]  # (m², 4, 4)
    M += (1e-10 * np.trace(M, axis1=1, axis2=2) / 4.0)[:, None, None] * np.eye(4)
    b = r[idx]
    theta = np.linalg.solve(M, b[:, :, None])[:, :, 0]
    gain = np.einsum("ij,ij->i", theta, b)  # the objective at each candidate's optimum is −bᵀθ
    for k in np.argsort(-gain, kind="stable"):  # the best rising candidate (almost always the first)
        g = cols[:, idx[k]] @ theta[k]
        if np.all(np.diff(g[1:-1]) > 0):
            g[0], g[-1] = 2.0 * g[1] - g[2], 2.0 * g[-2] - g[-3]
            return g
    return None


@functools.lru_cache(maxsize=8)
def _centre_basis(n: int, offsets: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The columns ``1, t, ln(y + c), ln(1 + c − y)`` of :func:`parametric_centre` over ``n`` codes
    ``(n, 2 + 2m)`` and each candidate's four column indices ``(m², 4)`` (read-only, cached)."""
    y = np.arange(n, dtype=np.float64) / (n - 1)
    off = np.asarray(offsets, dtype=np.float64)
    m = off.size
    cols = np.empty((n, 2 + 2 * m))
    cols[:, 0], cols[:, 1] = 1.0, 2.0 * y - 1.0
    cols[:, 2 : 2 + m] = np.log(y[:, None] + off[None, :])
    cols[:, 2 + m :] = np.log(1.0 + off[None, :] - y[:, None])
    i1, i2 = np.meshgrid(np.arange(m) + 2, np.arange(m) + 2 + m, indexing="ij")
    idx = np.stack([np.zeros_like(i1), np.ones_like(i1), i1, i2], axis=-1).reshape(-1, 4)
    cols.flags.writeable = idx.flags.writeable = False
    return cols, idx


def _solve_channels(samples, lt, n, w, anchor, solver, smoothness, monotone, op, data_w=None, centred=False):
    """The per-channel solves of :func:`solve_response_debevec` (``op``: ``K`` for schur, else ``L``;
    ``data_w``: (n, 3) weights of the data rows, else ``w``; ``centred``: the smoothness pulls
    towards :func:`parametric_centre` of the same data instead of ``g'' = 0``)."""
    g = np.empty((n, 3))
    used, resid, lams, raised, centres = [], [], [], [], []
    for c in range(3):
        Z = samples[:, :, c].astype(np.intp)
        W = (w if data_w is None else data_w[:, c])[Z]
        keep = W.sum(axis=1) > 0
        Z, W = Z[keep], W[keep]
        N, P = Z.shape
        if N == 0:
            raise InputError(f"no sample is unclipped in any exposure in channel {'RGB'[c]}")
        W2 = W * W
        lam = float(smoothness)
        scale2 = W2.sum() / n  # λ' = λ · sqrt(mean data weight per code)
        system = _schur_system(Z, W2, lt, n, anchor) if solver == "schur" or centred else None
        gc = parametric_centre(*system) if centred else None
        if gc is not None and solver == "schur":
            Kgc = op @ gc
        k = 0
        while True:
            if solver == "schur":
                S, rhs = system
                l2 = lam * lam * scale2
                g[:, c] = _cholesky_solve(S + l2 * op, rhs if gc is None else rhs + l2 * Kgc)
            else:
                g[:, c] = _solve_full(Z, W, lt, n, op, lam * np.sqrt(scale2) * w[1:-1], anchor, solver, gc)
            # noise at the ends of the code range can bend g: double λ (≤ 5 times) until monotone
            if not monotone or lam == 0 or k >= 5 or np.all(np.diff(g[1:-1, c]) > 0):
                break
            lam *= 2.0
            k += 1
        # weighted data residual with the optimal x for this g
        x = ((W2 * (g[Z, c] - lt[None, :])).sum(axis=1)) / W2.sum(axis=1)
        r = W * (g[Z, c] - x[:, None] - lt[None, :])
        used.append(int(N))
        resid.append(float(np.sqrt(np.sum(r * r) / max(np.sum(W2), 1e-300))))
        lams.append(lam)
        raised.append(k)
        centres.append("zero" if gc is None else "parametric")
    return g, {"samples_used": used, "residual_rms": resid, "smoothness": lams, "smoothness_raised": raised,
               "solver": solver, "centre": centres}


def _schur_system(Z, W2, lt, n, anchor) -> tuple[np.ndarray, np.ndarray]:
    """Data part of the reduced normal equations ``S g = rhs`` (smoothness added by the caller).

    The per-sample unknowns are eliminated: ``S = G_gg − G_gx D⁻¹ G_xg`` with ``D`` diagonal, and
    ``G_gx D⁻¹ G_xg = Σ_i b_i b_iᵀ / c_i`` (``b_i``: the sample's P weights² at its codes) is
    accumulated over its ``N·P²`` entries with one ``bincount`` (cheaper than a sparse product).
    The anchor row ``g(anchor) = 0`` is included.
    """
    N, P = Z.shape
    zf = Z.ravel()
    cvec = W2.sum(axis=1)
    diag = np.bincount(zf, W2.ravel(), minlength=n)
    b_g = np.bincount(zf, (W2 * lt[None, :]).ravel(), minlength=n)
    b_x = -(W2 * lt[None, :]).sum(axis=1)
    scaled = W2 / np.sqrt(cvec)[:, None]  # b_i / sqrt(c_i)
    pair_index = (Z[:, :, None] * n + Z[:, None, :]).ravel()
    pair_weight = (scaled[:, :, None] * scaled[:, None, :]).ravel()
    S = np.diag(diag) - np.bincount(pair_index, pair_weight, minlength=n * n).reshape(n, n)
    # G_gx D⁻¹ b_x: sample i contributes −W2_ij · b_x,i / c_i at code Z_ij
    rhs = b_g - np.bincount(zf, (-W2 * (b_x / cvec)[:, None]).ravel(), minlength=n)
    S[anchor, anchor] += 1.0
    return S, rhs


def _cholesky_solve(S: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``S⁻¹ rhs`` for a symmetric positive definite ``S`` by Cholesky (least squares if it is not)."""
    try:
        L = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(S, rhs, rcond=None)[0]
    y = _lower_solve(L, rhs)
    return _lower_solve(L.T[::-1, ::-1], y[::-1])[::-1]  # Lᵀ x = y, reversed into a lower triangle


def _lower_solve(L: np.ndarray, b: np.ndarray, block: int = 32) -> np.ndarray:
    """``L⁻¹ b`` for a lower-triangular ``L`` by block forward substitution (numpy has no
    triangular solver; a full LU of ``L`` would cost twice the Cholesky factorisation)."""
    x = np.array(b, dtype=np.float64)
    n = x.shape[0]
    for i in range(0, n, block):
        j = min(i + block, n)
        x[i:j] = np.linalg.solve(L[i:j, i:j], x[i:j])
        x[j:] -= L[j:, i:j] @ x[i:j]
    return x


def _design_matrix(Z, W, lt, n, L, ws, anchor, centre=None):
    """The paper's sparse system ``A [g; x] = b`` (data rows, smoothness rows ``ws · L (g − centre)``,
    anchor row)."""
    import scipy.sparse as sp

    N, P = Z.shape
    wf = W.ravel()
    r = np.arange(N * P)
    i = np.repeat(np.arange(N), P)
    data = sp.csr_matrix(
        (np.r_[wf, -wf], (np.r_[r, r], np.r_[Z.ravel(), n + i])), shape=(N * P, n + N)
    )
    smooth = sp.hstack([sp.diags(ws) @ L, sp.csr_matrix((n - 2, N))])
    anchor_row = sp.csr_matrix(([1.0], ([0], [anchor])), shape=(1, n + N))
    A = sp.vstack([data, smooth, anchor_row]).tocsr()
    smooth_b = np.zeros(n - 2) if centre is None else ws * (L @ centre)
    b = np.r_[wf * np.tile(lt, N), smooth_b, 0.0]
    return A, b


def _solve_full(Z, W, lt, n, L, ws, anchor, solver, centre=None) -> np.ndarray:
    import scipy.sparse.linalg as spla

    A, b = _design_matrix(Z, W, lt, n, L, ws, anchor, centre)
    if solver == "lsqr":
        sol = spla.lsqr(A, b, atol=1e-12, btol=1e-12, iter_lim=20 * A.shape[1])[0]
    else:
        M = (A.T @ A).tocsc()
        sol = spla.spsolve(M, A.T @ b)
    return sol[:n]


def debevec_merge_luts(g_lut: np.ndarray, times: np.ndarray, weights: np.ndarray):
    """Lookup tables of the merge ``ln E = Σ w (g − ln Δt) / Σ w``.

    Parameters
    ----------
    g_lut : (N, 3) float64, ``g`` at every input code
    times : (P,) seconds
    weights : (N,) or (N, 3) float64

    Returns
    -------
    num : (P, N, 3) float64, ``w(z) (g(z) − ln Δt_j)``
    den : (N, 3) float64, ``w(z)`` (the same for every exposure)
    """
    lt = np.log(np.asarray(times, dtype=np.float64))
    w = weights.reshape(weights.shape[0], -1) * np.ones((1, 3))
    num = w[None] * (g_lut[None] - lt[:, None, None])
    return num, w
