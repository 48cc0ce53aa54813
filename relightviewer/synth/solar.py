"""The sun's position from place and clock time: NREL's Solar Position Algorithm (SPA).

:func:`solar_position` implements Reda & Andreas (2004) step by step — Earth heliocentric
position from the VSOP87 periodic terms (:mod:`._spa_tables`), nutation, aberration, apparent
sidereal time, geocentric then topocentric (parallax) right ascension and declination, the
topocentric hour angle, and refraction from pressure and temperature — stated by its authors to
be accurate to ±0.0003° from −2000 to 6000.  Vectorised over times and places (numpy), float64.

Time: an aware :class:`datetime.datetime` (any UTC offset), a UTC POSIX timestamp, or an
ISO 8601 string with an offset (``2003-10-17T12:30:30-07:00``, ``…Z``).  ``ΔT = TT − UT1``
defaults to the Espenak & Meeus (2006) polynomials (1 s of ΔT moves the sun by ~0.0001°), ``ΔUT1``
to 0 (|UT1 − UTC| < 0.9 s: < 0.004° in hour angle).

World frame (shared/DESIGN.md and :mod:`relightviewer.synth.sky`): +Y up, north −Z, east +X;
``north_deg`` turns it: the compass bearing (degrees clockwise from true north) of the world −Z
axis, the probe's default view.

References
----------
I. Reda and A. Andreas, "Solar position algorithm for solar radiation applications", Solar
Energy 76(5), 577–589, 2004 (NREL/TP-560-34302, revised 2008).  F. Espenak and J. Meeus,
"Polynomial expressions for Delta T", NASA Five Millennium Canon of Solar Eclipses, 2006.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta, timezone

import numpy as np

from relightviewer.errors import InputError
from relightviewer.synth import _spa_tables as T

__all__ = [
    "SolarPosition",
    "solar_position",
    "julian_day",
    "delta_t",
    "parse_time",
    "sun_direction",
    "azimuth_elevation_to_direction",
    "day_of_year",
    "parse_offset",
    "PhotoPlaceTime",
    "photo_place_time",
]

_L = [np.array(t) for t in T.L_TERMS]
_B = [np.array(t) for t in T.B_TERMS]
_R = [np.array(t) for t in T.R_TERMS]
_NUT_Y = np.array(T.NUTATION_Y, dtype=np.float64)  # (63, 5)
_NUT_ABCD = np.array(T.NUTATION_ABCD)  # (63, 4)


@dataclass(frozen=True)
class SolarPosition:
    """Topocentric sun position (degrees; arrays when the inputs are).

    zenith : topocentric zenith angle, refraction included
    azimuth : eastward from north (0 = N, 90 = E, 180 = S)
    elevation : 90 − zenith
    apparent_elevation_no_refraction : e0, before refraction
    declination, right_ascension, hour_angle : topocentric δ′, α′, H′
    equation_of_time : minutes (apparent − mean solar time)
    distance_au : Earth–Sun distance R
    """

    zenith: np.ndarray
    azimuth: np.ndarray
    elevation: np.ndarray
    apparent_elevation_no_refraction: np.ndarray
    declination: np.ndarray
    right_ascension: np.ndarray
    hour_angle: np.ndarray
    equation_of_time: np.ndarray
    distance_au: np.ndarray


# ----------------------------------------------------------------------------------------------
# Time
# ----------------------------------------------------------------------------------------------

_ISO_OFFSET = re.compile(r"(Z|[+-]\d\d(:?\d\d)?)$", re.IGNORECASE)


def parse_time(text: str, utc_offset: str | None = None) -> datetime:
    """An ISO 8601 date-time as an aware :class:`datetime`.

    ``2003-10-17T12:30:30-07:00``, ``2003-10-17 19:30:30Z``, fractional seconds allowed.  A time
    without an offset takes ``utc_offset`` (``"-07:00"``, ``"+5:30"``, ``"Z"``); with neither,
    an :class:`InputError` says what to add — a clock time alone does not say when the sun was.
    """
    s = str(text).strip()
    if not s:
        raise InputError("the time is empty; give an ISO 8601 date-time such as 2024-06-21T12:00:00+02:00")
    s2 = re.sub(r"z$", "+00:00", s, flags=re.IGNORECASE)
    try:
        when = datetime.fromisoformat(s2)
    except ValueError:
        raise InputError(f"{text!r} is not an ISO 8601 date-time (e.g. 2024-06-21T12:00:00+02:00)") from None
    if when.tzinfo is None:
        if utc_offset is None:
            raise InputError(
                f"{text!r} has no UTC offset; add one (…+02:00, …-07:00 or …Z for UTC) or give --utc-offset,"
                " so the sun's position is defined"
            )
        when = when.replace(tzinfo=parse_offset(utc_offset))
    return when


def parse_offset(text: str) -> timezone:
    """``"+02:00"``, ``"-0700"``, ``"+5"``, ``"Z"`` → a fixed :class:`datetime.timezone`."""
    s = str(text).strip()
    if s.upper() in ("Z", "UTC", "+00:00", "-00:00"):
        return UTC
    m = re.fullmatch(r"([+-])(\d{1,2})(?::?(\d\d))?", s)
    if not m:
        raise InputError(f"UTC offset {text!r} is not of the form +HH:MM, -HH:MM or Z")
    hours, minutes = int(m.group(2)), int(m.group(3) or 0)
    if hours > 14 or minutes >= 60:
        raise InputError(f"UTC offset {text!r} is outside -14:00 … +14:00")
    sign = 1 if m.group(1) == "+" else -1
    return timezone(sign * timedelta(hours=hours, minutes=minutes))


def _unix_seconds(when) -> np.ndarray:
    """UTC POSIX seconds of ``when`` (aware datetime, ISO string, number or sequences of them)."""
    if isinstance(when, str | datetime):
        when = [when]
        scalar = True
    else:
        scalar = np.ndim(when) == 0
        when = np.atleast_1d(np.asarray(when, dtype=object))
    out = np.empty(len(when))
    for i, w in enumerate(when):
        if isinstance(w, str):
            w = parse_time(w)
        if isinstance(w, datetime):
            if w.tzinfo is None:
                raise InputError(f"{w.isoformat()} has no time zone; pass an aware datetime (tzinfo set)")
            out[i] = w.timestamp()
        elif isinstance(w, np.datetime64):
            out[i] = (w - np.datetime64("1970-01-01T00:00:00")) / np.timedelta64(1, "s")
        else:
            out[i] = float(w)
    return out[0] if scalar else out


def julian_day(unix_seconds) -> np.ndarray:
    """Julian Day (UT) of UTC POSIX seconds (Reda & Andreas eq. 4 reduces to this for the
    Gregorian calendar)."""
    return np.asarray(unix_seconds, dtype=np.float64) / 86400.0 + 2440587.5


def delta_t(year) -> np.ndarray:
    """ΔT = TT − UT in seconds for a decimal year (Espenak & Meeus 2006 polynomials)."""
    y = np.asarray(year, dtype=np.float64)
    out = np.empty_like(y)
    u_long = (y - 1820.0) / 100.0
    out[...] = -20.0 + 32.0 * u_long**2  # long-term parabola (outside 1800 … 2150)
    pieces = [
        ((1800 <= y) & (y < 1860), lambda y: _poly(y - 1800.0, [13.72, -0.332447, 0.0068612, 0.0041116, -0.00037436,
                                                                 0.0000121272, -0.0000001699, 0.000000000875])),
        ((1860 <= y) & (y < 1900), lambda y: _poly(y - 1860.0, [7.62, 0.5737, -0.251754, 0.01680668, -0.0004473624,
                                                                 1.0 / 233174.0])),
        ((1900 <= y) & (y < 1920), lambda y: _poly(y - 1900.0, [-2.79, 1.494119, -0.0598939, 0.0061966,
                                                                 -0.000197])),
        ((1920 <= y) & (y < 1941), lambda y: _poly(y - 1920.0, [21.20, 0.84493, -0.076100, 0.0020936])),
        ((1941 <= y) & (y < 1961), lambda y: _poly(y - 1950.0, [29.07, 0.407, -1.0 / 233.0, 1.0 / 2547.0])),
        ((1961 <= y) & (y < 1986), lambda y: _poly(y - 1975.0, [45.45, 1.067, -1.0 / 260.0, -1.0 / 718.0])),
        ((1986 <= y) & (y < 2005), lambda y: _poly(y - 2000.0, [63.86, 0.3345, -0.060374, 0.0017275, 0.000651814,
                                                                 0.00002373599])),
        ((2005 <= y) & (y < 2050), lambda y: _poly(y - 2000.0, [62.92, 0.32217, 0.005589])),
        ((2050 <= y) & (y <= 2150), lambda y: -20.0 + 32.0 * ((y - 1820.0) / 100.0) ** 2 - 0.5628 * (2150.0 - y)),
    ]
    for mask, fn in pieces:
        if np.any(mask):
            out[mask] = fn(y[mask])
    return out


def _poly(t, coeffs):
    return sum(c * t**i for i, c in enumerate(coeffs))


def _decimal_year(jd: np.ndarray) -> np.ndarray:
    return 2000.0 + (jd - 2451545.0) / 365.25


# ----------------------------------------------------------------------------------------------
# SPA
# ----------------------------------------------------------------------------------------------


def _series(tables, jme: np.ndarray) -> np.ndarray:
    """``Σ_i (Σ_rows A cos(B + C·JME)) JME^i / 1e8`` (Reda & Andreas eq. 9–11)."""
    total = np.zeros_like(jme)
    for i, t in enumerate(tables):
        term = (t[:, 0][:, None] * np.cos(t[:, 1][:, None] + t[:, 2][:, None] * jme[None, :])).sum(axis=0)
        total += term * jme**i
    return total / 1e8


def solar_position(when, latitude, longitude, elevation=0.0, *, pressure=1013.25, temperature=12.0,
                   delta_t_s=None, delta_ut1=0.0, atmos_refract=0.5667) -> SolarPosition:
    """Topocentric solar position by NREL's SPA (Reda & Andreas 2004).

    Parameters
    ----------
    when : aware datetime, ISO 8601 string with offset, UTC POSIX seconds, or an array of them
    latitude, longitude : float or array
        Degrees; north and east positive.
    elevation : float
        Metres above sea level.
    pressure, temperature : float
        Mean annual local pressure (mbar) and temperature (°C), for refraction.
    delta_t_s : float, optional
        TT − UT1 in seconds (default: :func:`delta_t` of the date).
    delta_ut1 : float
        UT1 − UTC in seconds.
    atmos_refract : float
        Apparent atmospheric refraction at sunrise/sunset, degrees (refraction is applied only
        while the sun is above −(0.26667° + atmos_refract)).

    Examples
    --------
    The paper's example (Reda & Andreas 2004, Table A5.1):

    >>> p = solar_position("2003-10-17T12:30:30-07:00", 39.742476, -105.1786, 1830.14,
    ...                    pressure=820, temperature=11, delta_t_s=67)
    >>> round(float(p.zenith), 5), round(float(p.azimuth), 5)
    (50.11162, 194.34024)
    """
    secs = _unix_seconds(when)
    scalar = np.ndim(secs) == 0 and all(np.ndim(v) == 0 for v in (latitude, longitude, elevation))
    secs = np.atleast_1d(np.asarray(secs, dtype=np.float64))
    lat = np.atleast_1d(np.asarray(latitude, dtype=np.float64))
    lon = np.atleast_1d(np.asarray(longitude, dtype=np.float64))
    elev = np.atleast_1d(np.asarray(elevation, dtype=np.float64))
    if not np.all(np.isfinite(lat)) or np.any(np.abs(lat) > 90.0):
        raise InputError(f"latitude must be within -90 … 90 degrees, got {latitude}")
    if not np.all(np.isfinite(lon)) or np.any(np.abs(lon) > 180.0):
        raise InputError(f"longitude must be within -180 … 180 degrees, got {longitude}")
    if not np.all(np.isfinite(elev)):
        raise InputError(f"elevation must be a finite number of metres, got {elevation}")
    secs, lat, lon, elev = np.broadcast_arrays(secs, lat, lon, elev)
    shape = secs.shape
    secs, lat, lon, elev = (a.ravel().astype(np.float64) for a in (secs, lat, lon, elev))

    jd = julian_day(secs + delta_ut1)
    dt = delta_t(_decimal_year(jd)) if delta_t_s is None else np.broadcast_to(np.float64(delta_t_s), jd.shape)
    jde = jd + dt / 86400.0
    jc = (jd - 2451545.0) / 36525.0
    jce = (jde - 2451545.0) / 36525.0
    jme = jce / 10.0

    # 3.2 Earth heliocentric longitude, latitude (degrees) and radius vector (AU).
    l_deg = np.rad2deg(_series(_L, jme)) % 360.0
    b_deg = np.rad2deg(_series(_B, jme))
    r_au = _series(_R, jme)
    # 3.3 Geocentric longitude and latitude.
    theta = (l_deg + 180.0) % 360.0
    beta = -b_deg
    # 3.4 Nutation in longitude and obliquity.
    x = np.stack([
        297.85036 + 445267.111480 * jce - 0.0019142 * jce**2 + jce**3 / 189474.0,
        357.52772 + 35999.050340 * jce - 0.0001603 * jce**2 - jce**3 / 300000.0,
        134.96298 + 477198.867398 * jce + 0.0086972 * jce**2 + jce**3 / 56250.0,
        93.27191 + 483202.017538 * jce - 0.0036825 * jce**2 + jce**3 / 327270.0,
        125.04452 - 1934.136261 * jce + 0.0020708 * jce**2 + jce**3 / 450000.0,
    ])  # fmt: skip  (5, n)
    arg = np.deg2rad(_NUT_Y @ x)  # (63, n)
    a, b, c, d = (_NUT_ABCD[:, k][:, None] for k in range(4))
    dpsi = ((a + b * jce[None, :]) * np.sin(arg)).sum(axis=0) / 36e6
    deps = ((c + d * jce[None, :]) * np.cos(arg)).sum(axis=0) / 36e6
    # 3.5 True obliquity of the ecliptic.
    u = jme / 10.0
    eps0 = _poly(u, [84381.448, -4680.93, -1.55, 1999.25, -51.38, -249.67, -39.05, 7.12, 27.87, 5.79, 2.45])
    eps = eps0 / 3600.0 + deps
    # 3.6–3.7 Aberration correction and apparent sun longitude.
    lam = theta + dpsi - 20.4898 / (3600.0 * r_au)
    # 3.8 Apparent sidereal time at Greenwich.
    nu0 = (280.46061837 + 360.98564736629 * (jd - 2451545.0) + 0.000387933 * jc**2 - jc**3 / 38710000.0) % 360.0
    nu = nu0 + dpsi * np.cos(np.deg2rad(eps))
    # 3.9–3.10 Geocentric right ascension and declination.
    lam_r, eps_r, beta_r = np.deg2rad(lam), np.deg2rad(eps), np.deg2rad(beta)
    alpha = np.rad2deg(np.arctan2(np.sin(lam_r) * np.cos(eps_r) - np.tan(beta_r) * np.sin(eps_r),
                                  np.cos(lam_r))) % 360.0
    delta = np.rad2deg(np.arcsin(np.sin(beta_r) * np.cos(eps_r) + np.cos(beta_r) * np.sin(eps_r) * np.sin(lam_r)))
    # 3.11 Observer local hour angle.
    h = (nu + lon - alpha) % 360.0
    # 3.12 Topocentric right ascension and declination (parallax).
    xi = np.deg2rad(8.794 / (3600.0 * r_au))
    phi = np.deg2rad(lat)
    uu = np.arctan(0.99664719 * np.tan(phi))
    xx = np.cos(uu) + elev / 6378140.0 * np.cos(phi)
    yy = 0.99664719 * np.sin(uu) + elev / 6378140.0 * np.sin(phi)
    h_r, delta_r = np.deg2rad(h), np.deg2rad(delta)
    dalpha = np.arctan2(-xx * np.sin(xi) * np.sin(h_r), np.cos(delta_r) - xx * np.sin(xi) * np.cos(h_r))
    delta_p = np.arctan2((np.sin(delta_r) - yy * np.sin(xi)) * np.cos(dalpha),
                         np.cos(delta_r) - xx * np.sin(xi) * np.cos(h_r))
    alpha_p = (alpha + np.rad2deg(dalpha)) % 360.0
    h_p = h_r - dalpha
    # 3.13 Topocentric elevation, refraction, zenith.
    e0 = np.rad2deg(np.arcsin(np.sin(phi) * np.sin(delta_p) + np.cos(phi) * np.cos(delta_p) * np.cos(h_p)))
    de = (pressure / 1010.0) * (283.0 / (273.0 + temperature)) * 1.02 / (
        60.0 * np.tan(np.deg2rad(e0 + 10.3 / (e0 + 5.11))))
    de = np.where(e0 >= -(0.26667 + atmos_refract), de, 0.0)
    e = e0 + de
    zenith = 90.0 - e
    # 3.14 Topocentric azimuth (eastward from north).
    gamma = np.rad2deg(np.arctan2(np.sin(h_p), np.cos(h_p) * np.sin(phi) - np.tan(delta_p) * np.cos(phi)))
    azimuth = (gamma + 180.0) % 360.0
    # Equation of time (A.1): mean sun longitude M minus the apparent right ascension.
    m = _poly(jme, [280.4664567, 360007.6982779, 0.03032028, 1.0 / 49931.0, -1.0 / 15300.0, -1.0 / 2000000.0])
    eot = (m - 0.0057183 - alpha + dpsi * np.cos(eps_r)) % 360.0
    eot = np.where(eot > 180.0, eot - 360.0, eot) * 4.0

    def shaped(v):
        v = np.asarray(v, dtype=np.float64).reshape(shape)
        return v.reshape(()) if scalar else v

    return SolarPosition(shaped(zenith), shaped(azimuth), shaped(e), shaped(e0), shaped(np.rad2deg(delta_p)),
                         shaped(alpha_p), shaped(np.rad2deg(h_p) % 360.0), shaped(eot), shaped(r_au))


def azimuth_elevation_to_direction(azimuth_deg, elevation_deg, north_deg: float = 0.0) -> np.ndarray:
    """World direction ``(..., 3)`` of a compass azimuth (east of north) and elevation.

    ``north_deg`` is the compass bearing of the world −Z axis (0: −Z is north, +X east).
    """
    rel = np.deg2rad(np.asarray(azimuth_deg, dtype=np.float64) - float(north_deg))
    el = np.deg2rad(np.asarray(elevation_deg, dtype=np.float64))
    return np.stack([np.sin(rel) * np.cos(el), np.sin(el), -np.cos(rel) * np.cos(el)], axis=-1)


def sun_direction(when, latitude: float, longitude: float, elevation: float = 0.0, *, north_deg: float = 0.0,
                  **spa_options) -> np.ndarray:
    """Unit vector towards the sun ``(3,)`` (or ``(..., 3)``) in the world frame at a place and time.

    The clock-time counterpart of :func:`relightviewer.synth.sky.solar_direction` (which takes
    local solar time and a declination formula): SPA's topocentric azimuth and refracted
    elevation, turned by ``north_deg``.
    """
    p = solar_position(when, latitude, longitude, elevation, **spa_options)
    return azimuth_elevation_to_direction(p.azimuth, p.elevation, north_deg)


def day_of_year(when) -> int:
    """Day of the year (1 … 366) of ``when`` in UTC."""
    secs = float(_unix_seconds(when))
    return int(datetime.fromtimestamp(secs, UTC).timetuple().tm_yday)


@dataclass(frozen=True)
class PhotoPlaceTime:
    """Where and when a photo was taken, from its EXIF (see :func:`photo_place_time`)."""

    latitude: float
    longitude: float
    elevation: float | None
    when: datetime
    time_source: str  # which EXIF fields gave the time


def _ratio(v) -> float:
    if isinstance(v, tuple) and len(v) == 2:
        return float(v[0]) / float(v[1])
    return float(v)


def _dms(values, ref, positive: str, what: str, path) -> float:
    try:
        d, m, sec = (_ratio(v) for v in values)
    except (TypeError, ValueError, ZeroDivisionError):
        raise InputError(f"{path}: EXIF GPS {what} is unreadable ({values!r})") from None
    sign = -1.0 if str(ref).strip().upper()[:1] not in ("", positive) else 1.0
    value = sign * (d + m / 60.0 + sec / 3600.0)
    if not math.isfinite(value):
        raise InputError(f"{path}: EXIF GPS {what} is not a number")
    return value


_GPS_IFD, _EXIF_IFD = 0x8825, 0x8769
_DATETIME_ORIGINAL, _OFFSET_TIME_ORIGINAL, _SUBSEC_ORIGINAL, _DATETIME = 36867, 36881, 37521, 306


def photo_place_time(path, utc_offset: str | None = None) -> PhotoPlaceTime:
    """Latitude, longitude, altitude and capture time of a photo from its EXIF.

    Place: the GPS IFD (GPSLatitude/Ref, GPSLongitude/Ref, GPSAltitude/Ref).  Time, first found:
    DateTimeOriginal with OffsetTimeOriginal (the shutter time and its UTC offset, EXIF 2.31);
    GPSDateStamp + GPSTimeStamp (UTC, the GPS fix); DateTimeOriginal with ``utc_offset``.  A
    photo without GPS, or with a local time and no offset, is an :class:`InputError` that says
    what is missing.
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            exif = im.getexif()
            gps = dict(exif.get_ifd(_GPS_IFD))
            sub = dict(exif.get_ifd(_EXIF_IFD))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"{path}: not a readable photo ({exc})") from None
    if 2 not in gps or 4 not in gps:
        raise InputError(f"{path}: the photo's EXIF has no GPS position; give --lat and --lon")
    lat = _dms(gps[2], gps.get(1, "N"), "N", "latitude", path)
    lon = _dms(gps[4], gps.get(3, "E"), "E", "longitude", path)
    if abs(lat) > 90 or abs(lon) > 180:
        raise InputError(f"{path}: EXIF GPS position {lat}, {lon} is out of range")
    elevation = None
    if 6 in gps:
        try:
            elevation = _ratio(gps[6]) * (-1.0 if gps.get(5) in (1, b"\x01") else 1.0)
        except (TypeError, ValueError, ZeroDivisionError):
            elevation = None
    original = sub.get(_DATETIME_ORIGINAL) or exif.get(_DATETIME)
    local = None
    if original:
        try:
            local = datetime.strptime(str(original).strip().rstrip("\x00"), "%Y:%m:%d %H:%M:%S")
            subsec = str(sub.get(_SUBSEC_ORIGINAL, "")).strip().rstrip("\x00")
            if subsec.isdigit():
                local = local.replace(microsecond=int((subsec + "000000")[:6]))
        except ValueError:
            local = None
    offset = sub.get(_OFFSET_TIME_ORIGINAL)
    if local is not None and offset:
        when = local.replace(tzinfo=parse_offset(str(offset).strip().rstrip("\x00")))
        return PhotoPlaceTime(lat, lon, elevation, when, "DateTimeOriginal + OffsetTimeOriginal")
    if 7 in gps and 29 in gps:
        try:
            h, m, sec = (_ratio(v) for v in gps[7])
            day = datetime.strptime(str(gps[29]).strip().rstrip("\x00"), "%Y:%m:%d")
            when = day.replace(tzinfo=UTC) + timedelta(hours=h, minutes=m, seconds=sec)
            return PhotoPlaceTime(lat, lon, elevation, when, "GPSDateStamp + GPSTimeStamp (UTC)")
        except (TypeError, ValueError, ZeroDivisionError):
            pass
    if local is not None and utc_offset is not None:
        return PhotoPlaceTime(lat, lon, elevation, local.replace(tzinfo=parse_offset(utc_offset)),
                              "DateTimeOriginal + the given UTC offset")
    if local is not None:
        raise InputError(f"{path}: the photo's time {local:%Y-%m-%d %H:%M:%S} has no UTC offset in its EXIF; "
                         "give it with --utc-offset (e.g. +02:00)")
    raise InputError(f"{path}: the photo's EXIF has no capture time (DateTimeOriginal or GPS time); give --time")
