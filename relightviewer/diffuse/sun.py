"""Sun detection and splitting: a very bright, compact source becomes a directional light.

A real sun is ~10⁵ times brighter than the sky and half a degree wide; in a 1k probe it is a
handful of pixels carrying half of the irradiance (``rooitou_park``: 4 pixels above 6,500, peak
64,890 — past the float16 limit of 65,504 once exposed up, so everything here stays float32 or
float64).  A renderer lights better with such a sun as a directional light (hard shadows, an
exact highlight) plus the rest of the probe as smooth environment light.

Detection (:func:`detect_sun`), on the luminance ``Y`` (Rec. 709):

1. the brightest pixel must exceed ``min_contrast`` × the probe's median luminance;
2. the sun region is the 8-connected set of pixels around it with ``Y ≥ region_fraction`` ×
   peak (wrapping around the ±180° seam);
3. it must be compact — solid angle ≤ ``max_solid_angle`` (or four pixels of the probe, on
   coarse probes) — which rejects studio softboxes and bright windows;
4. its power above the surrounding sky must be ≥ ``min_power_fraction`` of the probe's power.

The sky level behind the sun (``fill``) is the per-channel median of a 2-pixel ring around the
region.  :func:`split_sun` replaces the region by ``fill``; the sun keeps exactly what was
removed, ``Σ (L − fill) Δω``, so probe-without-sun + sun conserves the power of the probe
exactly, and its irradiance to within the sun's angular size.

References
----------
P. Debevec et al., "Estimating Surface Reflectance Properties of a Complex Scene under Captured
Natural Illumination", USC ICT technical report ICT-TR-06.2004 (the sun as a separate source).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from relightviewer.diffuse.exact import LUMINANCE, _probe, latlong_pixel_moments
from relightviewer.errors import InputError

__all__ = ["SunInfo", "detect_sun", "split_sun", "sun_irradiance"]


@dataclass(frozen=True)
class SunInfo:
    """A detected sun.

    Attributes
    ----------
    direction : (3,) float64
        Unit vector *towards* the sun, world axes (+Y up).
    solid_angle : float
        Steradians covered by the sun region.
    radiance : (3,) float64
        Mean radiance of the region above the sky behind it (``irradiance / solid_angle``).
    irradiance : (3,) float64
        Irradiance at normal incidence (the sun's "power" as a directional light): a surface
        with normal ``n`` receives ``max(0, n·direction) · irradiance``.
    angular_radius : float
        Radius in radians of a disc of the same solid angle.
    peak : float
        Peak luminance (relative radiance units).
    pixels : int
        Pixels in the region.
    fill : (3,) float64
        Sky radiance that :func:`split_sun` puts in place of the sun.
    power_fraction : float
        Share of the probe's luminous power carried by the sun.
    """

    direction: np.ndarray
    solid_angle: float
    radiance: np.ndarray
    irradiance: np.ndarray
    angular_radius: float
    peak: float
    pixels: int
    fill: np.ndarray
    power_fraction: float

    @property
    def power(self) -> np.ndarray:
        """Alias of :attr:`irradiance` (irradiance at normal incidence, radiance × sr)."""
        return self.irradiance

    def to_dict(self) -> dict:
        """JSON-ready description (lists of floats)."""
        return {
            "direction": [float(v) for v in self.direction],
            "solid_angle_sr": float(self.solid_angle),
            "angular_radius_deg": float(np.degrees(self.angular_radius)),
            "radiance": [float(v) for v in self.radiance],
            "irradiance": [float(v) for v in self.irradiance],
            "peak_luminance": float(self.peak),
            "pixels": int(self.pixels),
            "fill_radiance": [float(v) for v in self.fill],
            "power_fraction": float(self.power_fraction),
        }


def _detect(latlong, min_contrast, region_fraction, max_solid_angle, min_power_fraction):
    from scipy import ndimage

    arr = latlong  # checked by the callers (detect_sun, split_sun)
    height, width = arr.shape[:2]
    y = arr.astype(np.float64) @ LUMINANCE
    py, px = np.unravel_index(int(np.argmax(y)), y.shape)
    peak = float(y[py, px])
    if peak <= 0.0:
        return None
    background = float(np.median(y))
    if peak < min_contrast * background:
        return None
    shift = width // 2 - px
    yr = np.roll(y, shift, axis=1)
    labels, _ = ndimage.label(yr >= region_fraction * peak, structure=np.ones((3, 3), bool))
    region = np.roll(labels == labels[py, (px + shift) % width], -shift, axis=1)
    s2, cs, band, sphi, cphi, dphi = latlong_pixel_moments(height, width)
    sa = np.broadcast_to((band * dphi)[:, None], (height, width))
    solid_angle = float(sa[region].sum())
    if solid_angle > max(max_solid_angle, 4.0 * float(sa[py, px])):
        return None
    ring = np.roll(
        ndimage.binary_dilation(np.roll(region, shift, axis=1), structure=np.ones((3, 3), bool), iterations=2),
        -shift,
        axis=1,
    ) & ~region
    fill = np.median(arr[ring].astype(np.float64), axis=0) if np.any(ring) else np.zeros(3)
    fill = np.maximum(fill, 0.0)
    excess = arr[region].astype(np.float64) - fill  # (n, 3)
    w = sa[region]
    irradiance = np.maximum((excess * w[:, None]).sum(axis=0), 0.0)
    total = float((y * sa).sum())
    power_fraction = float(irradiance @ LUMINANCE) / total if total > 0 else 0.0
    if power_fraction < min_power_fraction:
        return None
    rows, cols = np.nonzero(region)
    m = np.stack([s2[rows] * sphi[cols], cs[rows] * dphi, -s2[rows] * cphi[cols]], axis=-1)  # ∫ω dω per pixel
    vec = ((excess @ LUMINANCE)[:, None] * m).sum(axis=0)
    norm = float(np.linalg.norm(vec))
    if not norm > 0:
        return None
    info = SunInfo(
        direction=vec / norm,
        solid_angle=solid_angle,
        radiance=irradiance / solid_angle,
        irradiance=irradiance,
        angular_radius=float(np.arccos(np.clip(1.0 - solid_angle / (2.0 * np.pi), -1.0, 1.0))),
        peak=peak,
        pixels=int(region.sum()),
        fill=fill,
        power_fraction=power_fraction,
    )
    return info, region


def detect_sun(
    latlong: np.ndarray,
    *,
    min_contrast: float = 1000.0,
    region_fraction: float = 0.01,
    max_solid_angle: float = 5e-3,
    min_power_fraction: float = 0.01,
) -> SunInfo | None:
    """Find a sun in a lat-long probe (criteria in the module docstring); ``None`` if there is none.

    Parameters
    ----------
    latlong : (H, W, 3) array_like
        Radiance (float32 or float64; values far above 65,504 are fine).
    min_contrast : float
        Peak luminance over median luminance needed to consider a sun.
    region_fraction : float
        Pixels brighter than this fraction of the peak (and connected to it) form the sun.
    max_solid_angle : float
        Largest sun region in steradians (5e-3 sr ≈ a disc of 2.3° radius).
    min_power_fraction : float
        Smallest share of the probe's luminous power the sun must carry.
    """
    found = _detect(_probe(latlong), min_contrast, region_fraction, max_solid_angle, min_power_fraction)
    return None if found is None else found[0]


def split_sun(latlong: np.ndarray, **options) -> tuple[np.ndarray, SunInfo | None]:
    """Remove the sun from a probe: ``(probe_without_sun (H, W, 3) float32, SunInfo or None)``.

    The sun's pixels are replaced by the surrounding sky radiance ``fill``; ``SunInfo`` carries
    exactly the removed power.  Without a sun the probe comes back unchanged (a float32 copy).
    Options are those of :func:`detect_sun`.
    """
    arr = _probe(latlong)
    found = _detect(
        arr,
        options.pop("min_contrast", 1000.0),
        options.pop("region_fraction", 0.01),
        options.pop("max_solid_angle", 5e-3),
        options.pop("min_power_fraction", 0.01),
    )
    if options:
        raise InputError(f"unknown sun option(s): {', '.join(sorted(options))}")
    out = np.array(arr, dtype=np.float32, copy=True)
    if found is None:
        return out, None
    info, region = found
    out[region] = info.fill.astype(np.float32)
    return out, info


def sun_irradiance(sun: SunInfo, normals: np.ndarray) -> np.ndarray:
    """Irradiance of the sun as a directional light at unit ``normals (..., 3)``: ``(..., 3)`` float64."""
    n = np.asarray(normals, dtype=np.float64)
    return np.maximum(n @ sun.direction, 0.0)[..., None] * sun.irradiance
