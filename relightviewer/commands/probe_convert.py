"""``relightviewer probe convert``: change a light probe's layout, size and orientation."""

from __future__ import annotations

import argparse

from relightviewer.tasks.ldr_output import add_tone_arguments

HELP = "convert a light probe between layouts (lat-long, angular, mirror ball, crosses, strip, faces)"
DESCRIPTION = """\
Convert a light probe to another layout, size or orientation.

Layouts: latlong (equirectangular 2:1), angular (Debevec light probe, square), mirrorball
(orthographic chrome ball, square), cross-h (4:3), cross-v (HDR Shop, 3:4), strip or cube (OpenEXR
cube envmap, 1:6), faces (six files NAME_px NAME_nx NAME_py NAME_ny NAME_pz NAME_nz, each a GL face
that uploads to a cube texture unchanged).

The input layout is detected from the OpenEXR envmap attribute and the aspect ratio; a square
image is taken as a mirror ball when its name contains ball/mirror/chrome/sphere and as an
angular map when it contains angular/angmap/probe, otherwise give --from.  Downsampling is
area-correct and conserves the probe's power (Σ radiance × solid angle); cube faces wrap at
their edges.  The format follows the output suffix (.hdr, .exr, .png, ...); .exr lat-longs and
strips are OpenEXR environment maps: tagged with the envmap attribute, pixels where OpenEXR's
ImfEnvmap puts them (tagged inputs are read that way; envmap to envmap is converted on those
grids).  An 8-bit output (.png, .jpg, .tif) is tone-mapped
(default: Reinhard with auto exposure, one exposure for all six faces; --exposure, --tonemap,
--gamma), never clipped; the exposure used is printed.

--rotate YAW,PITCH,ROLL (degrees) turns the probe: yaw about +Y (up), pitch about +X, roll
about +Z; yaw 90 moves what was straight ahead (the lat-long centre, -Z) to -X.

examples:
  relightviewer probe convert park.hdr --to cross-v -o park_cross.exr
  relightviewer probe convert park.hdr --to faces --size 512 -o sky.hdr     (sky_px.hdr ... sky_nz.hdr)
  relightviewer probe convert KernerEnvCube.exr --to latlong --size 512 -o kerner_ll.exr
  relightviewer probe convert ball.hdr --from mirrorball --to latlong -o ll.hdr
  relightviewer probe convert park.hdr --to latlong --rotate 90,0,0 -o park_turned.hdr
  relightviewer probe convert 'sky_{face}.hdr' --to latlong -o sky_ll.hdr
  relightviewer probe convert park.hdr --to cross-h -o park_cross.png --exposure -1 --tonemap aces
"""

TO_CHOICES = ("latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "cube", "faces")
FROM_CHOICES = ("latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "faces")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "input",
        metavar="IN",
        help="probe file, six-face folder, or face pattern with {face} (px nx py ny pz nz)",
    )
    parser.add_argument(
        "-o", "--output", required=True, metavar="OUT", help="output file (faces: NAME.ext -> NAME_px.ext ...)"
    )
    parser.add_argument("--to", required=True, choices=TO_CHOICES, help="output layout")
    parser.add_argument("--from", dest="src", choices=FROM_CHOICES, help="input layout (default: detected)")
    parser.add_argument(
        "--size",
        type=int,
        metavar="N",
        help="output size: lat-long height, cube face side or disk side (default: about the input's resolution)",
    )
    parser.add_argument("--rotate", metavar="YAW,PITCH,ROLL", help="rotate the probe by these angles in degrees")
    parser.add_argument("--half", action="store_true", help="write .exr as float16 (clamps above 65504)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    add_tone_arguments(parser)


#: Options whose flag is not ``--<option>`` (for :class:`~relightviewer.errors.OptionError` messages).
FLAGS = {"layout": "--from", "rotation": "--rotate"}


def run(args) -> int:
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks.convert import ConvertOptions, run_convert
    from relightviewer.tasks.ldr_output import tone_from_args
    from relightviewer.tasks.parsing import parse_rotation

    options = ConvertOptions(args.input, to="strip" if args.to == "cube" else args.to, layout=args.src, size=args.size,
                             rotation=parse_rotation(args.rotate) if args.rotate else None, output=args.output,
                             half=args.half, tone=tone_from_args(args))  # fmt: skip
    result = run_convert(options, ConsoleProgress("probe convert", enabled=not args.quiet), stream=True)
    if not args.quiet:
        shape = "×".join(str(s) for s in result.shape[:-1][::-1])
        print(f"{args.input} ({result.layout}) -> {', '.join(str(p) for p in result.written)} ({args.to}, {shape})")
        if result.tone is not None:
            print(f"probe convert: {result.tone.describe()}")
    return 0
