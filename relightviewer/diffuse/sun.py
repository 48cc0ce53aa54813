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


#: Rows of float64 luminance per band (about 16 MB): :func:`_detect` never holds a full-size
#: luminance, mask or label image, so a 16384×8192 probe costs its own pixels and a few bands.
_BAND_PIXELS = 1 << 21


def _band_rows(width: int, rows: int | None) -> int:
    return max(1, int(rows) if rows is not None else _BAND_PIXELS // max(int(width), 1))


def _luminance_bands(arr, rows: int):
    """``(y0, Y)`` for every band of ``rows`` rows: Rec. 709 luminance, float64."""
    for y0 in range(0, arr.shape[0], rows):
        yield y0, arr[y0 : y0 + rows].astype(np.float64) @ LUMINANCE


def _order_keys(y: np.ndarray) -> np.ndarray:
    """uint32 keys of ``y`` rounded to float32 that sort as the values do (sign-magnitude flip)."""
    bits = y.astype(np.float32).view(np.uint32)
    return np.where(bits & np.uint32(0x80000000), ~bits, bits | np.uint32(0x80000000))


def _key_value(key: int) -> float:
    bits = key & 0x7FFFFFFF if key & 0x80000000 else ~key & 0xFFFFFFFF
    return float(np.array([bits], dtype=np.uint32).view(np.float32)[0])


def _band_median(arr, rows: int, hist_hi: np.ndarray, count: int) -> float:
    """Median of the float32-rounded luminance from two 16-bit histogram passes (exact for those
    values; within 6e-8 of the float64 median, immaterial for a contrast test)."""
    ranks = (count // 2,) if count % 2 else (count // 2 - 1, count // 2)
    cum = np.cumsum(hist_hi)
    his = sorted({int(np.searchsorted(cum, r, side="right")) for r in ranks})
    lows = {h: np.zeros(1 << 16, dtype=np.int64) for h in his}
    for _, y in _luminance_bands(arr, rows):
        k = _order_keys(y).reshape(-1)
        hi = k >> np.uint32(16)
        for h in his:
            sel = k[hi == h]
            if sel.size:
                lows[h] += np.bincount((sel & np.uint32(0xFFFF)).astype(np.int64), minlength=1 << 16)
    values = []
    for r in ranks:
        h = int(np.searchsorted(cum, r, side="right"))
        below = int(cum[h - 1]) if h > 0 else 0
        lo = int(np.searchsorted(np.cumsum(lows[h]), r - below, side="right"))
        values.append(_key_value((h << 16) | lo))
    return float(np.mean(values))


def _detect(latlong, min_contrast, region_fraction, max_solid_angle, min_power_fraction, rows=None):
    """Sun detection in bands of ``rows`` rows (default about 16 MB of float64 luminance).

    Pass 1: peak (first brightest pixel), total luminous power, a histogram for the median;
    pass 2 (only past the contrast test): the rows holding pixels above the region threshold; the
    8-connected region is then labelled in the rows around the peak that hold such pixels (the
    region cannot reach past a row without any), so no full-size mask is made.
    """
    from scipy import ndimage

    arr = latlong  # checked by the callers (detect_sun, split_sun)
    height, width = arr.shape[:2]
    rows = _band_rows(width, rows)
    s2, cs, band, sphi, cphi, dphi = latlong_pixel_moments(height, width)
    row_sa = band * dphi
    peak, py, px, total = -np.inf, 0, 0, 0.0
    hist = np.zeros(1 << 16, dtype=np.int64)
    for y0, y in _luminance_bands(arr, rows):
        i = int(np.argmax(y))
        if y.reshape(-1)[i] > peak:
            peak = float(y.reshape(-1)[i])
            py, px = y0 + i // width, i % width
        total += float((y * row_sa[y0 : y0 + y.shape[0], None]).sum())
        hist += np.bincount((_order_keys(y).reshape(-1) >> np.uint32(16)).astype(np.int64), minlength=1 << 16)
    if peak <= 0.0:
        return None
    background = _band_median(arr, rows, hist, height * width)
    if peak < min_contrast * background:
        return None
    level = region_fraction * peak
    hot = np.zeros(height, dtype=bool)  # rows holding a pixel at or above the region threshold
    for y0, y in _luminance_bands(arr, rows):
        hot[y0 : y0 + y.shape[0]] = (y >= level).any(axis=1)
    r0 = py
    while r0 > 0 and hot[r0 - 1]:
        r0 -= 1
    r1 = py + 1
    while r1 < height and hot[r1]:
        r1 += 1
    # the window: the region's rows and the two rows of its ring on each side
    w0, w1 = max(r0 - 2, 0), min(r1 + 2, height)
    shift = width // 2 - px
    win = arr[w0:w1]
    yw = win.astype(np.float64) @ LUMINANCE
    yr = np.roll(yw, shift, axis=1)
    labels, _ = ndimage.label(yr >= level, structure=np.ones((3, 3), bool))
    region = np.roll(labels == labels[py - w0, (px + shift) % width], -shift, axis=1)
    del labels
    sa = np.broadcast_to(row_sa[w0:w1, None], region.shape)
    solid_angle = float(sa[region].sum())
    if solid_angle > max(max_solid_angle, 4.0 * float(row_sa[py])):
        return None
    ring = np.roll(
        ndimage.binary_dilation(np.roll(region, shift, axis=1), structure=np.ones((3, 3), bool), iterations=2),
        -shift,
        axis=1,
    ) & ~region
    fill = np.median(win[ring].astype(np.float64), axis=0) if np.any(ring) else np.zeros(3)
    fill = np.maximum(fill, 0.0)
    excess = win[region].astype(np.float64) - fill  # (n, 3)
    w = sa[region]
    irradiance = np.maximum((excess * w[:, None]).sum(axis=0), 0.0)
    power_fraction = float(irradiance @ LUMINANCE) / total if total > 0 else 0.0
    if power_fraction < min_power_fraction:
        return None
    rws, cols = np.nonzero(region)
    rws = rws + w0
    m = np.stack([s2[rws] * sphi[cols], cs[rws] * dphi, -s2[rws] * cphi[cols]], axis=-1)  # ∫ω dω per pixel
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
    return info, (w0, region)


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


def split_sun(latlong: np.ndarray, *, copy: bool = True, **options) -> tuple[np.ndarray, SunInfo | None]:
    """Remove the sun from a probe: ``(probe_without_sun (H, W, 3) float32, SunInfo or None)``.

    The sun's pixels are replaced by the surrounding sky radiance ``fill``; ``SunInfo`` carries
    exactly the removed power.  Without a sun the probe comes back unchanged (a float32 copy).
    Options are those of :func:`detect_sun`.  ``copy=False`` fills the sun into ``latlong``
    itself when it is a float32 array (a 16384×8192 probe is 1.5 GiB: no second one is made).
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
    out = np.array(arr, dtype=np.float32, copy=True) if copy or arr.dtype != np.float32 else arr
    if found is None:
        return out, None
    info, (w0, region) = found
    out[w0 : w0 + region.shape[0]][region] = info.fill.astype(np.float32)
    return out, info


def sun_irradiance(sun: SunInfo, normals: np.ndarray) -> np.ndarray:
    """Irradiance of the sun as a directional light at unit ``normals (..., 3)``: ``(..., 3)`` float64."""
    n = np.asarray(normals, dtype=np.float64)
    return np.maximum(n @ sun.direction, 0.0)[..., None] * sun.irradiance
