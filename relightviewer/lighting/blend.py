"""Combining environments: the weighted mix of two light probes, and of their diffuse probes.

A sunny and an overcast probe mixed with a weight give a hazy sky — the thesis's proposal in
place of a "percentage of blocked sunlight" model.  Radiance adds linearly, so the blend of two
probes is ``L_w = (1 − w) L_a + w L_b`` pixel by pixel, and because irradiance is a linear
functional of radiance (``E(n) = ∫ L(ω) max(0, n·ω) dω``),

    E[L_w] = (1 − w) E[L_a] + w E[L_b]          (the same for SH coefficients)

— the diffuse probe of a blend **is** the blend of the diffuse probes.  A viewer that holds the
diffuse probes (or SH coefficients) of A and B mixes those instead of recomputing anything.

Where linearity holds exactly, and where it does not:

* SH projection (:func:`relightviewer.diffuse.sh.sh_project`) and the clamped-cosine
  convolution with a fixed window are linear: blend coefficients with :func:`blend_irradiance`.
* Exact summation at full resolution (:func:`relightviewer.diffuse.exact.exact_irradiance_map`)
  is linear: blend the maps with :func:`blend_irradiance_maps`.
* SH *maps* are clamped at zero (a sun makes the truncated series ring negative), and
  ``max(0, ·)`` is not linear: where a map was clamped, the blend of the maps differs from the
  map of the blend.  Blend the coefficients, then evaluate.  Likewise the ``"dering"`` window
  depends on the coefficients: apply it after blending.
* Exact summation over an area-downsampled source (``source_height``) places each coarse patch
  at its radiance-weighted mean direction, which depends on the radiance: blended maps then agree
  with the recomputation only to the method's own accuracy (~0.1 %).

References
----------
R. Ramamoorthi and P. Hanrahan, "An Efficient Representation for Irradiance Environment Maps",
SIGGRAPH 2001 (irradiance as a linear filter of the radiance).
"""

from __future__ import annotations

import math

import numpy as np

from relightviewer.errors import ShapeMismatchError
from relightviewer.progress import ProgressFn, report
from relightviewer.validate import check_layout, check_number, check_probe, check_sh_coeffs, probe_size

__all__ = ["check_weight", "blend_probes", "blend_irradiance", "blend_irradiance_maps", "BLEND_LAYOUTS"]

#: In-memory layouts the blend functions accept: lat-long ``(H, 2H, 3)`` and cube ``(6, N, N, 3)``.
BLEND_LAYOUTS = ("latlong", "cube")


def check_weight(weight) -> float:
    """The blend weight as a float in ``[0, 1]``; :class:`InputError` otherwise.

    ``0`` gives probe A, ``1`` gives probe B (:func:`relightviewer.validate.check_number`).
    """
    return check_number(weight, "blend weight", low=0.0, high=1.0, hint=" (0 = probe A, 1 = probe B)")


def _check_map(image, layout: str, name: str, what: str, finite: str = "raise") -> tuple[np.ndarray, int]:
    """A probe / irradiance map of ``layout`` (float32 or float64 kept: the mix is float64), and its size."""
    arr = check_probe(image, layout, f"{what} {name}", dtype=None, finite=finite)
    return arr, probe_size(arr.shape, layout)


def _blend(a, b, weight, layout: str, what: str, progress: ProgressFn | None, finite: str = "raise") -> np.ndarray:
    w = check_weight(weight)
    check_layout(layout, BLEND_LAYOUTS, "blend layout",
                 " (convert other layouts with relightviewer.probe.convert_probe first)")
    arr_a, size_a = _check_map(a, layout, "A", what, finite)
    arr_b, size_b = _check_map(b, layout, "B", what, finite)
    if size_a != size_b:
        from relightviewer.probe.convert import convert_probe

        size = max(size_a, size_b)
        report(progress, 0.0, f"resampling {what} {'A' if size_a < size else 'B'} to size {size}")
        if size_a < size:
            arr_a = convert_probe(arr_a, layout, layout, size=size, finite="allow")
        else:
            arr_b = convert_probe(arr_b, layout, layout, size=size, finite="allow")
    report(progress, 0.5, f"blending {what}s")
    if w == 0.0:
        out = np.array(arr_a, dtype=np.float32, copy=True)
    elif w == 1.0:
        out = np.array(arr_b, dtype=np.float32, copy=True)
    else:
        out = ((1.0 - w) * arr_a.astype(np.float64) + w * arr_b.astype(np.float64)).astype(np.float32)
    report(progress, 1.0, "blended")
    return out


def blend_probes(a, b, weight, *, layout: str = "latlong", progress: ProgressFn | None = None,
                 finite: str = "raise") -> np.ndarray:
    """Mix two light probes: ``(1 − weight) · a + weight · b``, float32.

    Parameters
    ----------
    a, b : (H, 2H, 3) or (6, N, N, 3) array
        Radiance in ``layout`` (values above 65,504 — a real sun — are kept exactly; integer
        arrays are taken as values, :mod:`relightviewer.validate`).  When the sizes differ, the
        smaller probe is resampled to the larger one's size first
        (:func:`relightviewer.probe.convert.convert_probe`, which conserves a sun's power), so
        no detail of either is lost.
    weight : float in [0, 1]
        ``0`` gives ``a``, ``1`` gives ``b`` (returned as exact copies).
    layout : {"latlong", "cube"}
    progress : callable, optional
        ``progress(fraction, message)``.
    finite : {"raise", "repair", "allow"}
        NaN/inf policy for ``a`` and ``b`` (:mod:`relightviewer.validate`; ``"allow"`` when the
        caller has checked them).  Each is scanned once, resampling included.

    Returns
    -------
    (H, 2H, 3) or (6, N, N, 3) float32
        The blended radiance (float64 arithmetic, float32 result).

    Raises
    ------
    InputError
        A weight outside [0, 1] (or not a number), pixels that are not real numbers (bool,
        complex ...), non-finite pixels.
    ShapeMismatchError
        An array that is not of ``layout``.

    Examples
    --------
    >>> import numpy as np
    >>> sunny, cloudy = np.full((4, 8, 3), 2.0, np.float32), np.ones((4, 8, 3), np.float32)
    >>> float(blend_probes(sunny, cloudy, 0.25)[0, 0, 0])
    1.75
    """
    return _blend(a, b, weight, layout, "probe", progress, finite)


def blend_irradiance_maps(e_a, e_b, weight, *, layout: str = "latlong") -> np.ndarray:
    """Mix two diffuse (irradiance) probes: the diffuse probe of the blended light probe.

    Exactly equal (to float rounding) to the irradiance map of :func:`blend_probes` ``(a, b,
    weight)`` for maps computed by a linear method — exact summation at full resolution, or SH
    maps that were nowhere clamped (see the module docstring; blend SH *coefficients* with
    :func:`blend_irradiance` otherwise).

    Parameters
    ----------
    e_a, e_b : (S, 2S, 3) or (6, S, S, 3) float array
        Irradiance maps (radiance units × sr) in ``layout``; different sizes are resampled to the
        larger.
    weight : float in [0, 1]
    layout : {"latlong", "cube"}

    Returns
    -------
    float32 array of the larger input's shape.
    """
    return _blend(e_a, e_b, weight, layout, "irradiance map", None)


def blend_irradiance(sh_a, sh_b, weight) -> np.ndarray:
    """Mix two SH coefficient sets: the coefficients of the blended probe, ``(K, 3)`` float64.

    Works for radiance coefficients (:func:`relightviewer.diffuse.sh.sh_project`) and for
    irradiance coefficients made with one fixed window (:func:`~relightviewer.diffuse.sh.sh_irradiance_coeffs`);
    both are linear in the probe, so the result equals the projection of
    :func:`blend_probes` ``(a, b, weight)`` to float rounding.  (Apply a coefficient-dependent
    window such as ``"dering"`` to the blended *radiance* coefficients.)

    Parameters
    ----------
    sh_a, sh_b : (K, 3) array_like
        Coefficients of one order (``K = (order + 1)²``) and one basis.
    weight : float in [0, 1]

    Returns
    -------
    (K, 3) float64

    Examples
    --------
    >>> import numpy as np
    >>> blend_irradiance(np.ones((9, 3)), np.zeros((9, 3)), 0.75)[0].tolist()
    [0.25, 0.25, 0.25]
    """
    w = check_weight(weight)
    ca = check_sh_coeffs(sh_a, "SH coefficients A")
    cb = check_sh_coeffs(sh_b, "SH coefficients B")
    if ca.shape != cb.shape:
        raise ShapeMismatchError(
            f"SH coefficients of different orders cannot be blended: A has {ca.shape[0]} "
            f"(order {math.isqrt(ca.shape[0]) - 1}), B has {cb.shape[0]} (order {math.isqrt(cb.shape[0]) - 1}); "
            "project both probes at one order"
        )
    return (1.0 - w) * ca + w * cb
