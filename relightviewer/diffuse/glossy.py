"""Glossy prefiltered environment levels: the probe convolved with a GGX or Phong lobe.

For materials between diffuse and mirror the renderer looks the reflected direction ``r`` up in
a *prefiltered* copy of the probe, one per roughness (the split-sum approximation with
``n = v = r``, Karis 2013):

``L_pre(r) = ∫ L(ω) D(h) max(0, r·ω) dω / ∫ D(h) max(0, r·ω) dω``,  ``h = (r + ω)/|r + ω|``

with the GGX / Trowbridge–Reitz distribution ``D(h) = α² / (π ((r·h)² (α² − 1) + 1)²)``,
``α = roughness²`` and ``(r·h)² = (1 + r·ω)/2`` — or, for ``lobe="phong"``, the weight
``max(0, r·ω)^s`` with the equivalent exponent ``s = 2/α² − 2``.  This is the weighting that
Karis's importance-sampled estimator converges to; here it is summed *exactly* over the probe's
patches (:mod:`relightviewer.diffuse.exact`: luminance-centroid directions, so a sun keeps its
place) on a source area-downsampled just enough for the lobe — its pixels about a third of
the lobe's width ``α`` — and written at a resolution that also follows the lobe (smaller maps
for rougher levels, like mip levels: :func:`level_sizes`).  A constant probe stays constant (the weights are
normalised), so the white-furnace test holds for every level.

Compute these only when a scene has glossy materials: each level costs
``(output directions) × (source patches)`` kernel evaluations: roughness 0.25 (α = 0.0625)
is a 128×64 map from a 256×128 source, ~2.7·10⁸ evaluations, a few seconds; rougher levels
are far cheaper.

References
----------
B. Karis, "Real Shading in Unreal Engine 4", SIGGRAPH 2013 course notes.  B. Walter et al.,
"Microfacet Models for Refraction through Rough Surfaces", EGSR 2007 (GGX).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from relightviewer.diffuse.exact import _latlong_patches, _probe, kernel_sum, latlong_pixel_moments, output_directions
from relightviewer.errors import InputError
from relightviewer.progress import ProgressFn, report

__all__ = ["GlossyLevel", "LOBES", "DEFAULT_ROUGHNESS", "prefilter_glossy", "glossy_weight", "level_sizes"]

#: Lobe names.
LOBES = ("ggx", "phong")
#: Default roughness levels (perceptual roughness; α = roughness²).
DEFAULT_ROUGHNESS = (0.25, 0.5, 0.75, 1.0)


@dataclass(frozen=True)
class GlossyLevel:
    """One prefiltered level.

    Attributes
    ----------
    roughness : float
        Perceptual roughness (α = roughness²).
    map : float32 array
        ``(size, 2·size, 3)`` lat-long or ``(6, size, size, 3)`` cube of prefiltered radiance.
    source_height : int
        Rows of the source the level was summed from.
    lobe : str
        ``"ggx"`` or ``"phong"``.
    """

    roughness: float
    map: np.ndarray
    source_height: int
    lobe: str

    @property
    def alpha(self) -> float:
        return self.roughness**2


def glossy_weight(t: np.ndarray, alpha: float, lobe: str = "ggx") -> np.ndarray:
    """Lobe weight of a direction at cosine ``t = r·ω`` from the lobe axis (unnormalised), in place."""
    if lobe == "ggx":
        a2 = alpha * alpha
        np.maximum(t, 0.0, out=t)
        den = (0.5 * (1.0 + t)) * (a2 - 1.0) + 1.0
        np.square(den, out=den)
        t *= a2 / np.pi
        t /= den
        return t
    if lobe == "phong":
        s = 2.0 / (alpha * alpha) - 2.0
        np.maximum(t, 0.0, out=t)
        return np.power(t, s + 1.0, out=t)  # D ∝ t^s times the max(0, r·ω) factor
    raise InputError(f"unknown glossy lobe {lobe!r}; choose one of {', '.join(LOBES)}")


def level_sizes(roughness: float, probe_height: int) -> tuple[int, int]:
    """``(output size, source rows)`` for a roughness, powers of two following the lobe width α.

    Output pixels about α/1.5 wide (the renderer's bilinear lookup interpolates a lobe that
    smooth), within [8, 128] rows; source pixels about α/3 wide, within [16, probe height].
    """
    alpha = max(float(roughness) ** 2, 1e-4)
    out = int(min(128, max(8, 2 ** int(np.round(np.log2(1.5 * np.pi / alpha))))))
    src = int(min(probe_height, max(16, 2 ** int(np.round(np.log2(3.0 * np.pi / alpha))))))
    return out, src


def prefilter_glossy(
    latlong: np.ndarray,
    roughness=DEFAULT_ROUGHNESS,
    *,
    lobe: str = "ggx",
    layout: str = "latlong",
    size: int | None = None,
    source_height: int | None = None,
    progress: ProgressFn | None = None,
) -> list[GlossyLevel]:
    """Prefiltered glossy levels of a lat-long probe, one per roughness.

    Parameters
    ----------
    latlong : (H, W, 3) float array
        Radiance, lat-long.
    roughness : float or sequence of float
        Perceptual roughness values in (0, 1]; ``α = roughness²``.  (Roughness 0 is the probe
        itself: use it directly.)
    lobe : {"ggx", "phong"}
    layout : {"latlong", "cube"}
    size : int, optional
        Output size for every level (default per level, :func:`level_sizes`).
    source_height : int, optional
        Source rows for every level (default per level, :func:`level_sizes`).
    progress : callable, optional

    Returns
    -------
    list of GlossyLevel
        In the order of ``roughness``; maps float32, ``≥ 0``.
    """
    arr = _probe(latlong)
    if lobe not in LOBES:
        raise InputError(f"unknown glossy lobe {lobe!r}; choose one of {', '.join(LOBES)}")
    values = [float(roughness)] if np.isscalar(roughness) else [float(r) for r in roughness]
    if not values:
        raise InputError("give at least one roughness value")
    for r in values:
        if not (0.0 < r <= 1.0):
            raise InputError(f"roughness {r:g} is outside (0, 1]; roughness 0 is the probe itself")
    levels = []
    for i, r in enumerate(values):
        out_size, src_rows = level_sizes(r, arr.shape[0])
        out_size = size or out_size
        src_rows = source_height or src_rows
        patches = _latlong_patches(arr, src_rows)
        _, _, band, _, _, dphi = latlong_pixel_moments(patches.height, patches.width)
        omega = np.repeat(band * dphi, patches.width)
        weights = np.concatenate([patches.power, omega[:, None]], axis=1)  # (N, 4): RGB power, solid angle
        dirs = output_directions(layout, out_size)
        alpha = r * r

        def kernel(t, j0, j1, w, alpha=alpha):
            return glossy_weight(t, alpha, lobe) @ w

        def sub(fraction, message, i=i):
            report(progress, (i + fraction) / len(values), f"roughness {values[i]:g}: {message}")

        acc = kernel_sum(dirs.reshape(-1, 3), patches.directions, weights, kernel,
                         progress=sub if progress is not None else None, message="prefiltering")
        with np.errstate(invalid="ignore", divide="ignore"):
            pre = np.where(acc[:, 3:4] > 0, acc[:, :3] / acc[:, 3:4], 0.0)
        levels.append(GlossyLevel(r, np.maximum(pre, 0.0).reshape(dirs.shape).astype(np.float32),
                                  patches.height, lobe))
    report(progress, 1.0, "done")
    return levels
