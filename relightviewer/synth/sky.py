"""Physically based sun-and-sky light probes: Preetham 1999 clear skies, CIE overcast skies.

Every model here is a :class:`SkyModel`: ``radiance(directions)`` gives the diffuse sky and
the ground (no sun), and ``sun_direction`` / ``sun_radiance`` / ``sun_solid_angle`` describe the
sun disc separately, so that a renderer can treat the sun as a directional light with exact
shadows and :func:`render_latlong` can draw it into a lat-long probe with its real solid angle.

Units
-----
All radiances are luminance-weighted linear Rec. 709 / sRGB-primary RGB in units of
:data:`RADIANCE_UNIT` = 10⁴ cd/m² (so that ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` is the
luminance in 10⁴ cd/m²).  A clear-sky zenith is then about 0.3–1.5, a sunlit wall about 1 and
the noon sun about 1.4·10⁵ — far above the float16 maximum 65504, as a real sun is.

World frame (shared/DESIGN.md): right-handed, +Y up; north = −Z, east = +X, south = +Z.  The
lat-long azimuth φ = 0 (image centre) is therefore north and φ = +90° (u = 0.75) is east.

Constants and their sources
---------------------------
* Sky luminance and chromaticity distributions: Preetham, Shirley & Smits (1999), the Perez
  et al. (1993) all-weather formula with the turbidity-dependent coefficients of their
  Appendix A.2 and the zenith luminance / chromaticity fits of their Appendix A.2 (zenith
  luminance in kcd/m²).
* Sun: extraterrestrial luminous solar constant E₀ = 133.8 klx (CIE; Darula, Kittler &
  Gueymard 2005), corrected for the Earth–Sun distance (Spencer 1971, first harmonic
  1 + 0.033 cos(2πJ/365)); sun disc angular radius 0.2666° (mean semi-diameter 16′), so
  Ω_sun = 2π(1 − cos 0.2666°) = 6.80·10⁻⁵ sr and the extraterrestrial sun luminance is
  E₀/Ω_sun ≈ 1.97·10⁹ cd/m².  Taken as spectrally flat in luminance-weighted RGB.
* Atmospheric attenuation of the direct beam, per channel at representative wavelengths
  610 / 550 / 465 nm (Preetham 1999 Appendix A.2 uses the same two terms spectrally):
  Rayleigh optical depth τ_R(λ) = 0.008735 λ⁻⁴·⁰⁸ (λ in µm, Leckner 1978), aerosol (Ångström)
  τ_a(λ) = β λ⁻ᵅ with α = 1.3 and β = 0.04608 T − 0.04586 (Preetham 1999).  Ozone and water
  vapour absorption are neglected (a few per cent in the visible).  Relative optical air mass
  from Kasten & Young (1989).
* Turbidity T (Linke-type: haze + molecules over molecules alone): 2 is a very clear, 3 a
  clear and 6 a hazy sky (Preetham 1999, Fig. 2 and the Linke turbidity climatologies).  The
  default :data:`DEFAULT_TURBIDITY` = 2.0 gives, at the default site's equinox noon (solar
  altitude 52.6°), a direct-normal illuminance of about 105 klx and a diffuse fraction of
  the global horizontal illuminance of about 23 % (sky 25 klx, sun 83 klx).  Measured clear
  skies give 10–20 %; Preetham's sky is known to be too bright towards the horizon at low
  turbidity (Zotti, Wilkie & Purgathofer, "A critical review of the Preetham skylight
  model", WSCG 2007), which is where the extra diffuse light comes from.
* CIE standard overcast sky (Moon & Spencer 1942; CIE S 011/E:2003 sky type 1):
  L(θ) = L_z (1 + 2 cos θ)/3, whose horizontal illuminance is E_h = (7π/9) L_z; E_h from the
  Krochmann & Seidl (1974) fit E_h = 300 + 21000 sin γ_s lux (γ_s the solar altitude).
  Neutral (D65 white, R = G = B).
* Ground: a Lambertian plane of albedo :data:`DEFAULT_GROUND_ALBEDO` (grass and paths, ~0.15)
  lit by the sky and sun, L_g = ρ E_h / π, uniform below the horizon.
* Sun position: hour angle from local solar time, declination from Cooper (1969),
  δ = 23.45° sin(2π (284 + J)/365) (Duffie & Beckman, *Solar Engineering of Thermal
  Processes*, eq. 1.6.1a).  Default site: 36.99° N (Santa Cruz, California, the College 8
  residence hall), day 80 (21 March, the equinox).

References
----------
.. [1] A. J. Preetham, P. Shirley, B. Smits, "A practical analytic model for daylight",
   SIGGRAPH 1999, pp. 91–100.
.. [2] R. Perez, R. Seals, J. Michalsky, "All-weather model for sky luminance distribution",
   Solar Energy 50(3), 1993.
.. [3] S. Darula, R. Kittler, C. A. Gueymard, "Reference luminous solar constant and solar
   luminance for illuminance calculations", Solar Energy 79(5), 2005.
.. [4] F. Kasten, A. T. Young, "Revised optical air mass tables and approximation formula",
   Applied Optics 28(22), 1989.
.. [5] B. Leckner, "The spectral distribution of solar radiation at the earth's surface",
   Solar Energy 20, 1978.
.. [6] P. Moon, D. E. Spencer, "Illumination from a non-uniform sky", Illum. Eng. 37, 1942.
.. [7] J. Krochmann, M. Seidl, "Quantitative data on daylight for illuminating engineering",
   Lighting Research and Technology 6(3), 1974.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from relightviewer.errors import InputError
from relightviewer.probe.layouts import latlong_directions, latlong_solid_angles

__all__ = [
    "RADIANCE_UNIT",
    "SUN_ANGULAR_RADIUS",
    "SUN_SOLID_ANGLE",
    "LUMINOUS_SOLAR_CONSTANT",
    "DEFAULT_LATITUDE",
    "DEFAULT_DAY",
    "DEFAULT_TURBIDITY",
    "DEFAULT_GROUND_ALBEDO",
    "XYZ_TO_RGB",
    "luminance",
    "solar_direction",
    "air_mass",
    "sun_transmittance",
    "SkyModel",
    "PreethamSky",
    "CIEOvercastSky",
    "render_latlong",
    "horizontal_illuminance",
    "sun_coverage",
    "snap_to_latlong",
]

#: Probe radiance unit in cd/m² (pixel value 1.0 = 10⁴ cd/m²).
RADIANCE_UNIT = 1.0e4
#: Mean angular radius of the solar disc, radians (16′).
SUN_ANGULAR_RADIUS = np.deg2rad(0.2666)
#: Solid angle of the solar disc, steradians (≈ 6.80e-5).
SUN_SOLID_ANGLE = 2.0 * np.pi * (1.0 - np.cos(SUN_ANGULAR_RADIUS))
#: Extraterrestrial illuminance at 1 AU, lux (Darula, Kittler & Gueymard 2005).
LUMINOUS_SOLAR_CONSTANT = 133.8e3
#: Latitude of the default site, degrees north (UC Santa Cruz, College 8).
DEFAULT_LATITUDE = 36.99
#: Default day of the year (21 March).
DEFAULT_DAY = 80
#: Default Preetham turbidity (clear sky).
DEFAULT_TURBIDITY = 2.0
#: Default ground albedo (linear RGB; grass, paths and asphalt).
DEFAULT_GROUND_ALBEDO = (0.14, 0.16, 0.11)

#: CIE XYZ → linear sRGB (IEC 61966-2-1, D65).
XYZ_TO_RGB = np.array(
    [
        [3.2404542, -1.5371385, -0.4985314],
        [-0.9692660, 1.8760108, 0.0415560],
        [0.0556434, -0.2040259, 1.0572252],
    ]
)
_LUMA = np.array([0.2126, 0.7152, 0.0722])
#: Representative wavelengths (µm) of the R, G, B channels for beam attenuation.
_WAVELENGTHS = np.array([0.610, 0.550, 0.465])


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of linear RGB ``(..., 3)`` → ``(...)``."""
    return np.asarray(rgb, dtype=np.float64) @ _LUMA


def solar_direction(
    hour: float, day_of_year: int = DEFAULT_DAY, latitude_deg: float = DEFAULT_LATITUDE
) -> np.ndarray:
    """Unit vector towards the sun ``(3,) float64`` in the world frame (north −Z, east +X, up +Y).

    Parameters
    ----------
    hour : float
        Local solar time in hours (12 = solar noon).
    day_of_year : int
        1 … 366; sets the declination (Cooper 1969).
    latitude_deg : float
        Site latitude in degrees, north positive.
    """
    if not (0.0 <= hour <= 24.0):
        raise InputError(f"solar time must be in [0, 24] hours, got {hour}")
    lat = np.deg2rad(latitude_deg)
    decl = np.deg2rad(23.45) * np.sin(2.0 * np.pi * (284 + day_of_year) / 365.0)
    h = np.pi * (hour - 12.0) / 12.0
    up = np.sin(lat) * np.sin(decl) + np.cos(lat) * np.cos(decl) * np.cos(h)
    east = -np.cos(decl) * np.sin(h)
    north = np.cos(lat) * np.sin(decl) - np.sin(lat) * np.cos(decl) * np.cos(h)
    d = np.array([east, up, -north])
    return d / np.linalg.norm(d)


def snap_to_latlong(direction: np.ndarray, height: int) -> np.ndarray:
    """Move a direction ``(3,)`` to the centre of the lat-long pixel (``height`` rows) it falls in.

    A 512×256 probe pixel (~1.5e-4 sr at mid latitudes) is larger than the solar disc
    (6.8e-5 sr); centring the disc on a pixel keeps most of its energy in one pixel, so the
    probe's peak stays close to the sun's true radiance instead of being split over four
    pixels.  The shift is at most half a pixel (0.35° at 256 rows).
    """
    d = _normalise(direction)
    width = 2 * height
    theta = np.arccos(np.clip(d[1], -1.0, 1.0))
    phi = np.arctan2(d[0], -d[2])
    y = min(int(theta / np.pi * height), height - 1)
    x = int((phi / (2.0 * np.pi) + 0.5) * width) % width
    theta = np.pi * (y + 0.5) / height
    phi = 2.0 * np.pi * ((x + 0.5) / width - 0.5)
    return np.array([np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)])


def air_mass(zenith: np.ndarray) -> np.ndarray:
    """Relative optical air mass for a solar zenith angle in radians (Kasten & Young 1989)."""
    z = np.asarray(zenith, dtype=np.float64)
    zdeg = np.rad2deg(z)
    return 1.0 / (np.cos(z) + 0.50572 * np.maximum(96.07995 - zdeg, 1e-6) ** -1.6364)


def sun_transmittance(zenith: float, turbidity: float) -> np.ndarray:
    """Direct-beam transmittance ``(3,)`` for R, G, B: Rayleigh + Ångström aerosol extinction.

    ``exp(−m (τ_R(λ) + τ_a(λ)))`` with the constants in the module docstring.
    """
    m = air_mass(zenith)
    tau_r = 0.008735 * _WAVELENGTHS**-4.08
    beta = 0.04608 * turbidity - 0.04586
    tau_a = beta * _WAVELENGTHS**-1.3
    return np.exp(-m * (tau_r + tau_a))


def _xyY_to_rgb(x: np.ndarray, y: np.ndarray, Y: np.ndarray) -> np.ndarray:
    y = np.maximum(y, 1e-9)
    X = x * Y / y
    Z = (1.0 - x - y) * Y / y
    xyz = np.stack([X, Y, Z], axis=-1)
    return np.maximum(xyz @ XYZ_TO_RGB.T, 0.0)


def _normalise(directions: np.ndarray) -> np.ndarray:
    d = np.asarray(directions, dtype=np.float64)
    if d.shape[-1] != 3:
        raise InputError(f"directions must have shape (..., 3), got {d.shape}")
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)


@dataclass
class SkyModel:
    """Base of the sky models: diffuse sky + ground radiance, and an optional sun disc.

    Subclasses implement :meth:`sky_radiance` (upper hemisphere, no sun) and set
    ``sun_direction`` / ``sun_radiance`` (``None`` when there is no direct sun).
    """

    ground_albedo: tuple = DEFAULT_GROUND_ALBEDO
    sun_direction: np.ndarray | None = field(default=None, init=False)
    sun_radiance: np.ndarray | None = field(default=None, init=False)
    sun_solid_angle: float = field(default=SUN_SOLID_ANGLE, init=False)
    _ground: np.ndarray | None = field(default=None, init=False, repr=False)

    def sky_radiance(self, directions: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def sun_irradiance_normal(self) -> np.ndarray:
        """Direct-normal irradiance of the sun ``(3,)`` (radiance unit × sr); zeros without sun."""
        if self.sun_radiance is None:
            return np.zeros(3)
        return self.sun_radiance * self.sun_solid_angle

    def ground_radiance(self) -> np.ndarray:
        """Radiance ``(3,)`` of the Lambertian ground, ``ρ E_h / π``."""
        if self._ground is None:
            e_h = horizontal_illuminance(self, height=128)
            self._ground = np.asarray(self.ground_albedo, dtype=np.float64) * e_h["global"] / np.pi
        return self._ground

    def radiance(self, directions: np.ndarray) -> np.ndarray:
        """Sky (upper hemisphere) and ground (lower) radiance ``(..., 3) float64``, no sun disc."""
        d = _normalise(directions)
        up = d[..., 1] > 0.0
        out = np.empty(d.shape, dtype=np.float64)
        out[up] = self.sky_radiance(d[up])
        out[~up] = self.ground_radiance()
        return out


@dataclass
class PreethamSky(SkyModel):
    """Clear sky of Preetham, Shirley & Smits (1999) with a sun disc and a Lambertian ground.

    Parameters
    ----------
    sun : (3,) array_like
        Direction towards the sun (world frame), normalised here.  The sun must be above the
        horizon; the model is fitted for solar zenith angles up to about 85°.
    turbidity : float
        Preetham turbidity in [1.7, 10].
    ground_albedo : (3,) tuple
        Linear RGB albedo of the ground.
    """

    sun: np.ndarray = field(default_factory=lambda: solar_direction(12.0))
    turbidity: float = DEFAULT_TURBIDITY
    day_of_year: int = DEFAULT_DAY

    def __post_init__(self) -> None:
        s = _normalise(self.sun)
        if s[1] <= np.cos(np.deg2rad(88.0)):
            raise InputError(
                f"the sun is {np.rad2deg(np.arcsin(np.clip(s[1], -1, 1))):.1f}° above the horizon; the "
                "Preetham model needs at least 2° (use CIEOvercastSky for twilight or night)"
            )
        if not (1.7 <= self.turbidity <= 10.0):
            raise InputError(f"turbidity must be in [1.7, 10] (Preetham 1999), got {self.turbidity}")
        self.sun_direction = s
        self.theta_s = float(np.arccos(np.clip(s[1], -1.0, 1.0)))
        T = self.turbidity
        self._coef = {
            "Y": (0.1787 * T - 1.4630, -0.3554 * T + 0.4275, -0.0227 * T + 5.3251, 0.1206 * T - 2.5771,
                  -0.0670 * T + 0.3703),
            "x": (-0.0193 * T - 0.2592, -0.0665 * T + 0.0008, -0.0004 * T + 0.2125, -0.0641 * T - 0.8989,
                  -0.0033 * T + 0.0452),
            "y": (-0.0167 * T - 0.2608, -0.0950 * T + 0.0092, -0.0079 * T + 0.2102, -0.0441 * T - 1.6537,
                  -0.0109 * T + 0.0529),
        }
        ts = self.theta_s
        chi = (4.0 / 9.0 - T / 120.0) * (np.pi - 2.0 * ts)
        self.zenith_luminance = float((4.0453 * T - 4.9710) * np.tan(chi) - 0.2155 * T + 2.4192)  # kcd/m²
        tvec = np.array([T * T, T, 1.0])
        svec = np.array([ts**3, ts**2, ts, 1.0])
        mx = np.array(
            [[0.00166, -0.00375, 0.00209, 0.0], [-0.02903, 0.06377, -0.03202, 0.00394],
             [0.11693, -0.21196, 0.06052, 0.25886]]
        )
        my = np.array(
            [[0.00275, -0.00610, 0.00317, 0.0], [-0.04214, 0.08970, -0.04153, 0.00516],
             [0.15346, -0.26756, 0.06670, 0.26688]]
        )
        self.zenith_x = float(tvec @ mx @ svec)
        self.zenith_y = float(tvec @ my @ svec)
        distance = 1.0 + 0.033 * np.cos(2.0 * np.pi * self.day_of_year / 365.0)
        l_sun0 = LUMINOUS_SOLAR_CONSTANT * distance / SUN_SOLID_ANGLE / RADIANCE_UNIT
        self.sun_radiance = l_sun0 * sun_transmittance(self.theta_s, T)

    @staticmethod
    def _perez(coef, cos_theta, gamma):
        A, B, C, D, E = coef
        return (1.0 + A * np.exp(B / cos_theta)) * (1.0 + C * np.exp(D * gamma) + E * np.cos(gamma) ** 2)

    def sky_radiance(self, directions: np.ndarray) -> np.ndarray:
        """Preetham sky radiance ``(..., 3)`` for directions in the upper hemisphere."""
        d = _normalise(directions)
        cos_t = np.clip(d[..., 1], 1e-3, 1.0)
        gamma = np.arccos(np.clip(d @ self.sun_direction, -1.0, 1.0))
        ts = self.theta_s
        out = {}
        for key, zen in (("Y", self.zenith_luminance), ("x", self.zenith_x), ("y", self.zenith_y)):
            c = self._coef[key]
            out[key] = zen * self._perez(c, cos_t, gamma) / self._perez(c, 1.0, ts)
        Y = out["Y"] * 1000.0 / RADIANCE_UNIT  # kcd/m² → radiance unit
        return _xyY_to_rgb(out["x"], out["y"], Y)


@dataclass
class CIEOvercastSky(SkyModel):
    """CIE standard overcast sky (Moon & Spencer 1942), no direct sun, neutral colour.

    Parameters
    ----------
    solar_altitude_deg : float
        Solar altitude that sets the horizontal illuminance (Krochmann & Seidl 1974); the
        distribution itself does not depend on the sun.
    """

    solar_altitude_deg: float = 53.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.solar_altitude_deg <= 90.0):
            raise InputError(f"solar altitude must be in [0, 90] degrees, got {self.solar_altitude_deg}")
        self.horizontal_lux = 300.0 + 21000.0 * np.sin(np.deg2rad(self.solar_altitude_deg))
        self.zenith_cd = 9.0 / (7.0 * np.pi) * self.horizontal_lux

    def sky_radiance(self, directions: np.ndarray) -> np.ndarray:
        d = _normalise(directions)
        L = self.zenith_cd * (1.0 + 2.0 * np.clip(d[..., 1], 0.0, 1.0)) / 3.0 / RADIANCE_UNIT
        return np.repeat(L[..., None], 3, axis=-1)


def horizontal_illuminance(model: SkyModel, height: int = 256) -> dict:
    """Horizontal irradiance from the sky dome and the sun, numerically integrated.

    Returns ``{"sky": (3,), "sun": (3,), "global": (3,), "diffuse_fraction": float}`` in radiance
    unit × sr (multiply by :data:`RADIANCE_UNIT` for lux on the luminance channel).
    """
    d = latlong_directions(height)
    omega = latlong_solid_angles(height)
    upper = d[..., 1] > 0.0
    L = model.sky_radiance(d[upper])
    sky = np.einsum("n,nc->c", (d[upper][:, 1] * omega[upper]), L)
    if model.sun_direction is not None and model.sun_radiance is not None:
        sun = model.sun_irradiance_normal() * max(float(model.sun_direction[1]), 0.0)
    else:
        sun = np.zeros(3)
    total = sky + sun
    fraction = float(luminance(sky) / max(luminance(total), 1e-300))
    return {"sky": sky, "sun": sun, "global": total, "diffuse_fraction": fraction}


def render_latlong(model: SkyModel, height: int = 256, supersample: int = 16) -> np.ndarray:
    """Lat-long probe ``(height, 2·height, 3) float32`` of a sky model, sun disc included.

    The sun disc is drawn with its real solid angle: pixels within reach of the disc are
    supersampled ``supersample``² times to find the covered fraction, and the fractions are
    renormalised so that ``Σ fraction · Ω_pixel = Ω_sun`` exactly (energy conserving even when
    the disc is smaller than one pixel, as it is below 2048×1024).  A covered pixel holds
    ``fraction · L_sun + (1 − fraction) · L_sky``.
    """
    if height < 2:
        raise InputError(f"probe height must be at least 2 pixels, got {height}")
    width = 2 * height
    d = latlong_directions(height)
    image = model.radiance(d)
    if model.sun_direction is not None and model.sun_radiance is not None:
        frac = sun_coverage(model.sun_direction, height, supersample)
        rows, cols = np.nonzero(frac)
        f = frac[rows, cols][:, None]
        image[rows, cols] = f * model.sun_radiance + (1.0 - f) * image[rows, cols]
    assert image.shape == (height, width, 3)
    return image.astype(np.float32)


def sun_coverage(sun: np.ndarray, height: int, supersample: int = 16) -> np.ndarray:
    """Fraction ``(H, 2H) float64`` of each lat-long pixel covered by the solar disc.

    Normalised so that ``Σ fraction · Ω_pixel = SUN_SOLID_ANGLE``.
    """
    width = 2 * height
    s = _normalise(sun)
    theta_s = np.arccos(np.clip(s[1], -1.0, 1.0))
    phi_s = np.arctan2(s[0], -s[2])
    # Pixels whose centre lies within the disc radius plus one pixel diagonal (in angle).
    dy = np.pi / height
    reach = SUN_ANGULAR_RADIUS + 1.5 * dy
    y0 = max(int(np.floor((theta_s - reach) / dy)), 0)
    y1 = min(int(np.ceil((theta_s + reach) / dy)), height - 1)
    sin_min = max(np.sin(max(theta_s - reach, 1e-6)), 1e-6)
    half_w = min(reach / sin_min, np.pi)
    dx = 2.0 * np.pi / width
    xc = (phi_s / (2.0 * np.pi) + 0.5) * width
    nx = int(np.ceil(half_w / dx)) + 1
    cols = np.arange(int(np.floor(xc)) - nx, int(np.floor(xc)) + nx + 1) % width
    cols = np.unique(cols)
    rows = np.arange(y0, y1 + 1)
    sub = (np.arange(supersample) + 0.5) / supersample
    yy = (rows[:, None, None, None] + sub[None, None, :, None]) / height  # v
    xx = (cols[None, :, None, None] + sub[None, None, None, :]) / width  # u
    theta = np.pi * yy
    phi = 2.0 * np.pi * (xx - 0.5)
    dirs = np.stack(
        np.broadcast_arrays(np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)), axis=-1
    )
    # Weight each subsample by its solid angle (∝ sin θ) so the fraction is of solid angle.
    w = np.broadcast_to(np.sin(theta), dirs.shape[:-1])
    inside = (dirs @ s) >= np.cos(SUN_ANGULAR_RADIUS)
    frac_block = (inside * w).sum(axis=(2, 3)) / np.maximum(w.sum(axis=(2, 3)), 1e-300)
    frac = np.zeros((height, width))
    frac[np.ix_(rows, cols)] = frac_block
    omega = latlong_solid_angles(height)
    covered = float((frac * omega).sum())
    if covered <= 0.0:
        # Disc missed every subsample (tiny probe): put it in the pixel containing the centre.
        x, y = int(xc) % width, min(int(theta_s / dy), height - 1)
        frac[y, x] = 1.0
        covered = omega[y, x]
    frac *= SUN_SOLID_ANGLE / covered
    # On tiny probes f may exceed 1 (the disc's energy in fewer pixels than it covers): energy
    # (Σ f Ω = Ω_sun) is what is kept.
    return frac
