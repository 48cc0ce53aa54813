"""``relightviewer probe sun``: find the sun in a light probe and split it off as a directional light."""

from __future__ import annotations

import argparse

from relightviewer.tasks.ldr_output import add_tone_arguments

HELP = "detect the sun in a light probe (direction, size, power) and split it off as a directional light"
DESCRIPTION = """\
Find a very bright, compact source (a sun) in a light probe: its direction (unit vector towards
it, +Y up, the default view along -Z), solid angle and angular radius, mean radiance and its
irradiance at normal incidence — the colour of the equivalent directional light.  With -o the
probe is written without it (the sun's pixels filled with the sky around them); the removed
power is exactly the sun's, so probe-without-sun + directional sun lights a scene like the
original probe (with sharp shadows from the sun).  Values above 65504 stay exact (float32).

A sun must be --min-contrast times brighter than the probe's median, cover at most
--max-solid-angle sr (studio softboxes and windows do not count) and carry at least 1 % of the
probe's power.  Exit status 0 also when there is no sun (the JSON then says "sun": null).

examples:
  relightviewer probe sun park.hdr
  relightviewer probe sun park.hdr --json park_sun.json -o park_nosun.hdr
"""

FROM_CHOICES = ("latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "faces")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="IN", help="light probe (any layout `probe convert` reads)")
    parser.add_argument("-o", "--output", metavar="OUT", help="write the probe without the sun (lat-long)")
    parser.add_argument("--json", metavar="FILE", help="write the sun's parameters as JSON")
    parser.add_argument("--from", dest="src", choices=FROM_CHOICES, help="input layout (default: detected)")
    parser.add_argument("--min-contrast", type=float, default=1000.0, help="peak / median luminance (default 1000)")
    parser.add_argument("--max-solid-angle", type=float, default=5e-3, help="largest sun in sr (default 0.005)")
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing")
    add_tone_arguments(parser)  # -o OUT.png is tone-mapped, not clipped


#: Options whose flag is not ``--<option>`` (for :class:`~relightviewer.errors.OptionError` messages).
FLAGS = {"layout": "--from"}


def run(args) -> int:
    import json
    import math

    import numpy as np

    from relightviewer.diffuse.sun import split_sun
    from relightviewer.errors import InputError
    from relightviewer.imageio import atomic_write_bytes, check_image_outputs, check_outputs
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import probe_input_paths, read_probe, write_probe
    from relightviewer.tasks.ldr_output import tone_from_args, tonemap_output

    for flag, value in (("--min-contrast", args.min_contrast), ("--max-solid-angle", args.max_solid_angle)):
        if not (value > 0 and math.isfinite(value)):
            raise InputError(f"{flag} {value:g}: must be a positive number")
    check_outputs([args.output, args.json], probe_input_paths(args.input))
    check_image_outputs([args.output])
    tone = tone_from_args(args)
    image, layout = read_probe(args.input, args.src)
    latlong = image if layout == "latlong" else convert_probe(image, layout, "latlong")
    # in place: the probe was read for this command alone (a 16k probe is 1.5 GiB; no second copy)
    rest, sun = split_sun(latlong, copy=False, min_contrast=args.min_contrast, max_solid_angle=args.max_solid_angle)
    if args.json:
        doc = {"format": "relightviewer-sun", "version": 1, "input": str(args.input),
               "sun": None if sun is None else sun.to_dict()}
        atomic_write_bytes(args.json, (json.dumps(doc, indent=1) + "\n").encode("utf-8"))
    applied = None
    if args.output:
        data, applied = tonemap_output(args.output, rest, tone)
        write_probe(args.output, data, "latlong")
    if not args.quiet:
        if sun is None:
            print(f"probe sun: no sun in {args.input} (peak {float(np.max(latlong)):.4g})")
        else:
            d = sun.direction
            el = np.degrees(np.arcsin(np.clip(d[1], -1, 1)))
            az = np.degrees(np.arctan2(d[0], -d[2]))
            e = sun.irradiance
            print(f"probe sun: direction ({d[0]:.4f}, {d[1]:.4f}, {d[2]:.4f}) = elevation {el:.2f}°, azimuth "
                  f"{az:.2f}° from -Z towards +X; radius {np.degrees(sun.angular_radius):.2f}° "
                  f"({sun.solid_angle:.3g} sr, {sun.pixels} px); irradiance {e[0]:.4g} {e[1]:.4g} {e[2]:.4g} "
                  f"({100 * sun.power_fraction:.1f} % of the probe's power); peak {sun.peak:.4g}")
        for path in (args.output, args.json):
            if path:
                print(f"probe sun: wrote {path}" + (f"; {applied.describe()}" if applied and path == args.output
                                                     else ""))
    return 0
