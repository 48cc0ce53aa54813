"""Diffuse (irradiance) and glossy light probes, with the speed/accuracy knob exposed.

One front door, :func:`irradiance_map` (or :func:`compute_irradiance` for the details), picks
the method by name:

``"sh"``
    Spherical harmonics (Ramamoorthi & Hanrahan 2001, :mod:`.sh`): project, convolve with the
    clamped cosine, evaluate.  Milliseconds; accurate to ~1 % on soft skies, but a sun rings
    (tens of percent, negative lobes — windowed with ``window=`` and always clamped at 0).
``"exact"``
    Direct summation over the probe's pixels (:mod:`.exact`), optionally on an
    area-downsampled source (``source_height``): the reference every other method is measured
    against.
``"auto"``
    Measures the candidates on a coarse version of this probe and takes the cheapest one whose
    error is below ``tolerance`` (:mod:`.auto`).

Irradiance is ``E(n) = ∫ L(ω) max(0, n·ω) dω`` (radiance 1 everywhere gives ``E = π``); a
Lambertian surface of albedo ``ρ`` reflects ``ρ E / π``.  Output maps are float32, never
negative, lat-long ``(size, 2·size, 3)`` or cube ``(6, size, size, 3)`` (OpenGL face order).
Other output layouts are conversions at the file boundary (``relightviewer probe diffuse --to``).
Input probes may be in any layout (``source_layout=``): angular maps, mirror balls and cube
maps (crosses, strips) are read straight from their pixels with their solid angles
(:mod:`.sources`), never converted to a lat-long first.

Also here: :func:`detect_sun` / :func:`split_sun` (:mod:`.sun`) and glossy prefiltered levels
(:mod:`.glossy`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from relightviewer.diffuse.auto import DEFAULT_TOLERANCE, AutoChoice, _choose, _choose_method, choose_method
from relightviewer.diffuse.exact import (
    MIN_SOURCE_HEIGHT,
    _exact_irradiance_latlong,
    _exact_irradiance_map,
    _probe,
    exact_irradiance_map,
    output_directions,
    source_factor,
)
from relightviewer.diffuse.glossy import GlossyLevel, prefilter_glossy
from relightviewer.diffuse.sh import (
    GLSL_SH9_IRRADIANCE,
    _sh_project,
    read_sh_json,
    sh_basis,
    sh_evaluate,
    sh_irradiance_coeffs,
    sh_irradiance_map,
    sh_project,
    write_sh_json,
)
from relightviewer.diffuse.sources import SOURCE_LAYOUTS, PixelSource, pixel_source, probe_sh_project, scan_source
from relightviewer.diffuse.sun import SunInfo, detect_sun, split_sun, sun_irradiance
from relightviewer.errors import InputError
from relightviewer.progress import ProgressFn, report

__all__ = [
    "METHODS",
    "IrradianceResult",
    "compute_irradiance",
    "irradiance_map",
    "sh_project",
    "probe_sh_project",
    "SOURCE_LAYOUTS",
    "PixelSource",
    "pixel_source",
    "sh_irradiance_coeffs",
    "sh_evaluate",
    "sh_irradiance_map",
    "write_sh_json",
    "read_sh_json",
    "GLSL_SH9_IRRADIANCE",
    "exact_irradiance_map",
    "choose_method",
    "AutoChoice",
    "SunInfo",
    "detect_sun",
    "split_sun",
    "sun_irradiance",
    "prefilter_glossy",
    "GlossyLevel",
]

#: Method names of the front door.
METHODS = ("sh", "exact", "auto")


@dataclass
class IrradianceResult:
    """An irradiance map and how it was made.

    Attributes
    ----------
    map : float32 array
        ``(size, 2·size, 3)`` lat-long or ``(6, size, size, 3)`` cube; ``≥ 0``.
    method : str
        ``"sh"`` or ``"exact"`` (what actually ran, also for ``auto``).
    order, window : SH order and window (SH only).
    source_height : int or None
        Rows of the exact method's source (``None``: full resolution).
    radiance_coeffs : (K, 3) float64 or None
        The SH projection (SH only) — pass to :func:`write_sh_json`.
    choice : AutoChoice or None
        What ``auto`` measured.
    seconds : float
        Wall time.
    """

    map: np.ndarray
    method: str
    order: int | None = None
    window: str | None = None
    source_height: int | None = None
    radiance_coeffs: np.ndarray | None = None
    choice: AutoChoice | None = None
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    def describe(self) -> str:
        """One line: method, parameters, time."""
        if self.method == "sh":
            what = f"SH order {self.order}, window {self.window or 'none'}"
        else:
            what = "exact" + (f", source {2 * self.source_height}x{self.source_height}" if self.source_height else
                              ", full-resolution source")
        text = f"{what}: {self.seconds * 1e3:.1f} ms"
        if self.notes:
            text += " (" + "; ".join(self.notes) + ")"
        if self.choice is not None:
            text = self.choice.describe() + "; " + text
        return text


def compute_irradiance(
    probe_latlong: np.ndarray,
    method: str = "sh",
    *,
    source_layout: str = "latlong",
    layout: str = "latlong",
    size: int = 64,
    order: int = 2,
    window: str | None = None,
    source_height: int | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    progress: ProgressFn | None = None,
    finite: str = "raise",
) -> IrradianceResult:
    """Irradiance map of a lat-long probe by the named method, with what was done.

    Parameters
    ----------
    probe_latlong : (H, W, 3) array
        Radiance, lat-long layout (DESIGN.md); float32 keeps suns above 65,504 intact (float16
        and integer arrays are taken as values, :mod:`relightviewer.validate`).  With
        ``source_layout`` another layout's array (``(N, N, 3)`` disk, ``(6, N, N, 3)`` cube, a
        cross or strip image).
    method : {"sh", "exact", "auto"}
    source_layout : str
        ``"latlong"`` or one of :data:`SOURCE_LAYOUTS`: the probe is then read straight from its
        pixels (:mod:`.sources`).  ``"exact"`` at full resolution bins them into a lat-long patch
        grid with about as many patches as the probe has pixels (a multiple of ``size`` rows).
    layout : {"latlong", "cube"}
    size : int
        Output lat-long height (width ``2·size``) or cube face edge.
    order : int
        SH order (``"sh"`` only; default 2 = nine coefficients).
    window : {None, "none", "hann", "lanczos", "dering"}
        SH deringing window (``"sh"`` only); maps are clamped at 0 in every case.
    source_height : int, optional
        Rows of the area-downsampled source (``"exact"`` only; ``None`` = full resolution).
    tolerance : float
        ``"auto"`` only: largest ``max |E − E_exact| / mean E`` accepted.
    progress : callable, optional
        ``progress(fraction, message)``.
    finite : {"raise", "repair", "allow"}
        NaN/inf policy for the probe (:mod:`relightviewer.validate`; ``"allow"`` when the caller
        has checked it).  The probe is scanned once, whatever the method.
    """
    if method not in METHODS:
        raise InputError(f"unknown irradiance method {method!r}; choose one of {', '.join(METHODS)}")
    if source_layout != "latlong":
        src = pixel_source(probe_latlong, source_layout, finite=finite)
        return _compute_from_source(src, method, layout=layout, size=size, order=order, window=window,
                                    source_height=source_height, tolerance=tolerance, progress=progress)
    arr = _probe(probe_latlong, finite)
    dirs = output_directions(layout, size)
    n_out = int(np.prod(dirs.shape[:-1]))
    t0 = time.perf_counter()
    if method == "auto":
        report(progress, 0.0, "measuring candidates")
        choice = _choose_method(arr, tolerance, n_out=n_out)
        if choice.method == "sh":
            coeffs = choice.sh_coeffs[: (choice.order + 1) ** 2]
            out = sh_irradiance_map(sh_irradiance_coeffs(coeffs), layout, size)
            result = IrradianceResult(out, "sh", order=choice.order, window="none", radiance_coeffs=coeffs,
                                      choice=choice)
        else:
            if choice.patches is not None:  # the measured candidate's own patches
                out = _exact_irradiance_map(None, layout, size, patches=choice.patches, progress=progress)
            else:  # an extrapolated source height: the exact method's own (lean) path, as --method exact
                out = _exact_irradiance_map(arr, layout, size, choice.source_height, progress=progress)
            result = IrradianceResult(out, "exact", source_height=choice.source_height, choice=choice)
    elif method == "sh":
        coeffs = _sh_project(arr, order)
        out = sh_irradiance_map(sh_irradiance_coeffs(coeffs, window), layout, size)
        result = IrradianceResult(out, "sh", order=order, window=window or "none", radiance_coeffs=coeffs)
    else:
        h, w = arr.shape[:2]
        if h < MIN_SOURCE_HEIGHT:
            rep = -(-MIN_SOURCE_HEIGHT // h)
            h, w = h * rep, w * rep
        f = source_factor(h, w, source_height)
        out = _exact_irradiance_map(arr, layout, size, source_height, progress=progress)
        result = IrradianceResult(out, "exact", source_height=h // f if f > 1 else None)
    result.seconds = time.perf_counter() - t0
    report(progress, 1.0, "done")
    return result


def _full_bins_height(source: PixelSource, layout: str, size: int) -> int:
    """Rows of the lat-long patch grid for a full-resolution exact sum from ``source``: about as
    many patches as the source has pixels, and (lat-long output) a multiple of ``size`` so that
    the FFT path applies."""
    h = source.equivalent_height
    if layout != "latlong":
        return max(h, MIN_SOURCE_HEIGHT)
    # Half the equivalent height, rounded up to a multiple of size: each patch holds a few
    # pixels' exact power and first moment and the FFT path's first-order terms place them;
    # as accurate as one patch per pixel at a third of the cost (benchmarks/diffuse.md).
    return int(size) * max(1, -(-h // (2 * int(size))))


def _exact_from_patches(patches, layout: str, size: int, progress, *, full: bool) -> np.ndarray:
    """Exact irradiance map from a lat-long patch grid: the FFT path (first-order terms) for the
    full-resolution grid when the widths divide, else the direct sum (as for lat-long probes)."""
    wo = 2 * int(size)
    if full and layout == "latlong" and max(patches.width, wo) % min(patches.width, wo) == 0:
        return _exact_irradiance_latlong(None, size, patches=patches, progress=progress, first_order=True)
    return _exact_irradiance_map(None, layout, size, patches=patches, progress=progress)


def _compute_from_source(src: PixelSource, method: str, *, layout: str, size: int, order: int, window,
                         source_height: int | None, tolerance: float, progress) -> IrradianceResult:
    """:func:`compute_irradiance` of a probe read as pixel samples (:mod:`.sources`)."""
    output_directions(layout, size)  # checks layout and size before any work
    t0 = time.perf_counter()
    if method == "auto":
        report(progress, 0.0, "measuring candidates")
        # Bands 0-2 from the pixels (the fast nine-polynomial basis) and the 64-row reference in
        # one pass; band 4 (the order-4 candidate: Â_4 = π/24 weighs it little) from the
        # reference's 8192 patches, each its power at its centroid — recomputed from the
        # pixels only if order 4 wins.
        lc2, ref = scan_source(src, 2, 64)
        lc = np.zeros((25, 3))
        lc[:9] = lc2
        lc[9:] = (sh_basis(ref.directions, 4)[:, 9:].T @ ref.power)
        h_eq = src.equivalent_height
        dirs = output_directions(layout, size)
        choice = _choose(ref, lc, (h_eq, 2 * h_eq), tolerance, n_out=int(np.prod(dirs.shape[:-1])))
        if choice.method == "sh":
            coeffs = choice.sh_coeffs[: (choice.order + 1) ** 2]
            if choice.order > 2:
                coeffs = scan_source(src, choice.order, None)[0]
                choice.sh_coeffs = coeffs
            out = sh_irradiance_map(sh_irradiance_coeffs(coeffs), layout, size)
            result = IrradianceResult(out, "sh", order=choice.order, window="none", radiance_coeffs=coeffs,
                                      choice=choice)
        else:
            patches = choice.patches
            if patches is None:
                height = choice.source_height or _full_bins_height(src, layout, size)
                patches = scan_source(src, None, height)[1]
            out = _exact_from_patches(patches, layout, size, progress, full=choice.source_height is None)
            result = IrradianceResult(out, "exact", source_height=choice.source_height, choice=choice)
    elif method == "sh":
        coeffs = scan_source(src, order, None)[0]
        out = sh_irradiance_map(sh_irradiance_coeffs(coeffs, window), layout, size)
        result = IrradianceResult(out, "sh", order=order, window=window or "none", radiance_coeffs=coeffs)
    else:
        height = source_height or _full_bins_height(src, layout, size)
        patches = scan_source(src, None, height)[1]
        out = _exact_from_patches(patches, layout, size, progress, full=source_height is None)
        result = IrradianceResult(out, "exact", source_height=source_height)
    result.notes.append(f"read from the {src.layout} pixels, {src.pixel_count} with light"
                        + (f", binned into {2 * patches.height}x{patches.height} patches" if result.method == "exact"
                           else ""))
    result.seconds = time.perf_counter() - t0
    report(progress, 1.0, "done")
    return result


def irradiance_map(probe_latlong: np.ndarray, method: str = "sh", **options) -> np.ndarray:
    """Irradiance map (float32, ≥ 0) of a lat-long probe; options of :func:`compute_irradiance`.

    Examples
    --------
    >>> import numpy as np
    >>> e = irradiance_map(np.ones((32, 64, 3), np.float32), "sh", size=8)
    >>> bool(np.allclose(e, np.pi, rtol=1e-5))
    True
    >>> irradiance_map(np.ones((32, 64, 3), np.float32), "exact", layout="cube", size=4).shape
    (6, 4, 4, 3)
    """
    return compute_irradiance(probe_latlong, method, **options).map
