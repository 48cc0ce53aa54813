"""``relightviewer sky``: a clear-sky light probe for a place and a clock time (sun by NREL SPA)."""

from __future__ import annotations

import argparse

from relightviewer.tasks.ldr_output import add_tone_arguments

HELP = "clear-sky light probe for a place and time: the sun by NREL's SPA, the sky by Preetham 1999"
DESCRIPTION = """\
Where was the sun?  From latitude, longitude and an ISO 8601 time with its UTC offset (or from
a photo's EXIF GPS position and DateTimeOriginal), compute the sun's topocentric position by
NREL's Solar Position Algorithm (Reda & Andreas 2004: ±0.0003°; refraction from --pressure and
--temperature), then write a Preetham (1999) clear-sky lat-long probe with the sun disc at its
real size and brightness (-o, float32 .exr/.hdr: the sun is ~1e5, far above float16) and/or the
sun's position and direction as JSON (--json).

Directions follow the project frame (+Y up; the probe's centre, world -Z, is north unless
--north says which compass bearing it faces; east is +X then).  The Preetham sky needs the sun
at least 2° above the horizon; --json alone works at any time (night included).

examples:
  relightviewer sky --lat 39.742476 --lon -105.1786 --time 2003-10-17T12:30:30-07:00 --json sun.json
  relightviewer sky --lat 36.99 --lon -122.06 --time 2024-06-21T15:00:00-07:00 -o sky.exr --json sun.json
  relightviewer sky --from-photo IMG_0042.JPG --north 35 --turbidity 3 -o sky.exr
  relightviewer sky --from-photo IMG_0042.JPG --utc-offset +02:00 --json sun.json
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--lat", type=float, metavar="DEG", help="latitude, degrees north (south negative)")
    parser.add_argument("--lon", type=float, metavar="DEG", help="longitude, degrees east (west negative)")
    parser.add_argument("--time", metavar="ISO8601",
                        help="date and time with UTC offset, e.g. 2024-06-21T15:00:00+02:00")
    parser.add_argument("--utc-offset", metavar="+HH:MM", help="UTC offset for a --time or photo time without one")
    parser.add_argument("--from-photo", metavar="PHOTO",
                        help="take place (EXIF GPS) and time (DateTimeOriginal) from a photo")
    parser.add_argument("--elevation", type=float, metavar="M", help="metres above sea level (default: EXIF or 0)")
    parser.add_argument("--north", type=float, default=0.0, metavar="DEG",
                        help="compass bearing of the probe's centre (world -Z), degrees east of north (default 0)")
    parser.add_argument("--turbidity", type=float, default=2.0, metavar="T",
                        help="Preetham turbidity 1.7-10 (2 very clear, 3 clear, 6 hazy; default 2)")
    parser.add_argument("--pressure", type=float, default=1013.25, metavar="MBAR",
                        help="for refraction (default 1013.25)")
    parser.add_argument("--temperature", type=float, default=12.0, metavar="C", help="for refraction (default 12)")
    parser.add_argument("--size", type=int, default=512, metavar="H", help="probe height (lat-long Hx2H; default 512)")
    parser.add_argument("-o", "--output", metavar="OUT",
                        help="the sky probe (.exr or .hdr; .png/.jpg/.tif: tone-mapped, see below)")
    parser.add_argument("--json", metavar="FILE", help="the sun's position and direction as JSON")
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing")
    add_tone_arguments(parser)


def run(args) -> int:
    import json
    import math
    from datetime import UTC

    from relightviewer.errors import InputError
    from relightviewer.imageio import atomic_write_bytes, check_image_outputs, check_outputs
    from relightviewer.synth.solar import (
        azimuth_elevation_to_direction,
        day_of_year,
        parse_time,
        photo_place_time,
        solar_position,
    )

    source = "given"
    elevation = args.elevation
    if args.from_photo:
        place = photo_place_time(args.from_photo, args.utc_offset)
        lat = place.latitude if args.lat is None else args.lat
        lon = place.longitude if args.lon is None else args.lon
        when = parse_time(args.time, args.utc_offset) if args.time else place.when
        if elevation is None:
            elevation = place.elevation
        source = f"{args.from_photo}: EXIF GPS, {place.time_source if not args.time else '--time'}"
    else:
        missing = [flag for flag, v in (("--lat", args.lat), ("--lon", args.lon), ("--time", args.time)) if v is None]
        if missing:
            raise InputError(f"give {', '.join(missing)} (or --from-photo PHOTO with GPS EXIF)")
        lat, lon, when = args.lat, args.lon, parse_time(args.time, args.utc_offset)
    elevation = 0.0 if elevation is None else elevation
    for flag, value in (("--north", args.north), ("--elevation", elevation), ("--pressure", args.pressure),
                        ("--temperature", args.temperature)):
        if not math.isfinite(value):
            raise InputError(f"{flag} must be a finite number, not {value}")
    if not (0 < args.pressure < 2000):
        raise InputError(f"--pressure {args.pressure:g} mbar is not an air pressure (sea level is 1013)")
    if not (-90 < args.temperature < 70):
        raise InputError(f"--temperature {args.temperature:g} °C is outside -90 … 70")
    if not (2 <= args.size <= 16384):
        raise InputError(f"--size {args.size}: the probe height must be 2 … 16384 pixels")
    if not (1.7 <= args.turbidity <= 10.0):
        raise InputError(f"--turbidity {args.turbidity:g}: Preetham's model covers 1.7 … 10")
    inputs = [args.from_photo] if args.from_photo else []
    check_outputs([args.output, args.json], inputs)
    check_image_outputs([args.output])
    from relightviewer.tasks.ldr_output import tone_from_args, tonemap_output

    tone = tone_from_args(args)

    pos = solar_position(when, lat, lon, elevation, pressure=args.pressure, temperature=args.temperature)
    zen, az, el = float(pos.zenith), float(pos.azimuth), float(pos.elevation)
    direction = azimuth_elevation_to_direction(az, el, args.north)
    say = (lambda text: None) if args.quiet else print
    utc = when.astimezone(UTC)
    say(f"sky: sun at {when.isoformat()} ({utc:%Y-%m-%d %H:%M:%S} UTC), {lat:.6f}, {lon:.6f}, {elevation:g} m: "
        f"elevation {el:.4f}°, azimuth {az:.4f}° (east of north), zenith {zen:.4f}°; world direction "
        f"({direction[0]:.5f}, {direction[1]:.5f}, {direction[2]:.5f}) with the probe's centre facing {args.north:g}°")
    sky = None
    if args.output:
        from relightviewer.synth.sky import PreethamSky, render_latlong

        if el < 2.0:
            raise InputError(f"the sun is {el:.2f}° above the horizon then; the Preetham sky needs at least 2° "
                             "(--json alone still gives the sun's position)")
        sky = PreethamSky(sun=direction, turbidity=args.turbidity, day_of_year=day_of_year(when))
    if args.json:
        doc = {
            "format": "relightviewer-sky-sun", "version": 1,
            "algorithm": "NREL SPA (Reda & Andreas 2004), topocentric, refraction included",
            "source": source,
            "latitude": lat, "longitude": lon, "elevation_m": elevation,
            "time": when.isoformat(), "time_utc": utc.isoformat(),
            "pressure_mbar": args.pressure, "temperature_c": args.temperature,
            "zenith_deg": zen, "azimuth_deg": az, "elevation_deg": el,
            "elevation_no_refraction_deg": float(pos.apparent_elevation_no_refraction),
            "declination_deg": float(pos.declination), "hour_angle_deg": float(pos.hour_angle),
            "equation_of_time_min": float(pos.equation_of_time), "distance_au": float(pos.distance_au),
            "north_deg": args.north,
            "direction": [float(v) for v in direction],
            "frame": "world: +Y up, probe centre = -Z (facing north_deg), +X = 90 deg clockwise from it",
        }  # fmt: skip
        if sky is not None:
            doc["turbidity"] = args.turbidity
            doc["sun_radiance"] = [float(v) for v in sky.sun_radiance]
            doc["sun_solid_angle_sr"] = float(sky.sun_solid_angle)
            doc["radiance_unit"] = "1e4 cd/m2 (relightviewer.synth.sky)"
        atomic_write_bytes(args.json, (json.dumps(doc, indent=1) + "\n").encode("utf-8"))
        say(f"sky: wrote {args.json}")
    if sky is not None:
        from relightviewer.probe.io import write_probe

        data, applied = tonemap_output(args.output, render_latlong(sky, args.size), tone)
        write_probe(args.output, data, "latlong")
        say(f"sky: wrote {args.output} ({2 * args.size}x{args.size} lat-long, turbidity {args.turbidity:g})"
            + (f"; {applied.describe()}" if applied else ""))
    return 0
