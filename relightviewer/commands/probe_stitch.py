"""``relightviewer probe stitch``: two 180°+ fisheyes (or a dual-fisheye frame) → one lat-long probe."""

from __future__ import annotations

import argparse

from relightviewer.tasks.ldr_output import add_tone_arguments

HELP = "stitch two opposite fisheye photos (or a dual-fisheye frame, or exposure sets) into a 360° probe"
DESCRIPTION = """\
Stitch two back-to-back fisheye photos into one lat-long light probe.

FRONT looks along -Z (image right = +X, up = +Y); BACK is the camera turned 180° about the
vertical axis.  Each image circle is found automatically from its rim (the outermost falling
edge into the dark outside along 720 rays, robust to flare and to circles cut by the frame; the
confidence is printed), or give --circle CX,CY,R twice, front first, in pixel coordinates; the
lens model maps every output pixel straight into both fisheyes; the two halves are blended
across a feathered band around the 90° seam; the colour of the two lenses is equalised in the
overlap; the back lens's rotation (yaw, pitch, roll) is refined by minimising the difference in
the overlap band (within ±50° of the horizon, away from the camera's own body and the sun) and
the seam residual is reported.

HDR: give each lens's exposures (FRONT files first, then the same number of BACK files) with
--times; each lens's bracket is merged (relightviewer.hdr, one response curve for both lenses)
before stitching, because merging needs the camera's unresampled codes and clipping flags.
A single pair of LDR photos is stitched as it is (display values, a preview, not radiance),
or decoded from sRGB to linear first with --srgb.

--fov is the angle the DETECTED RIM spans.  A real lens's rim (with its bright ring) lies a few
degrees past its nominal field of view: for the Samsung Gear 360 the rim circles (r≈678 px in a
2560×1280 frame) span about 202°, not the nominal 194-195° (at 194° the two halves miss each
other by ~8° at the seam); --refine-fov searches ±10° around --fov.  --rim-margin (2°) is kept
out of the blend, where the lens edge is vignetted and ringed.

--size is the output lat-long height (width 2 × size); default: the fisheye's own resolution.

An 8-bit OUT (.png, .jpg, .tif) of linear data (merged exposures, HDR frames, --srgb) is
tone-mapped (default Reinhard, auto exposure; see the 8-bit options) and the exposure printed;
a single pair of LDR photos is written as its display values unless --exposure/--tonemap say.

examples:
  relightviewer probe stitch front.jpg back.jpg -o probe.hdr --fov 194
  relightviewer probe stitch --dual gear360.png -o probe.png --size 1024
  relightviewer probe stitch --dual gear360.png --srgb --fov 202 -o probe.hdr
  relightviewer probe stitch f1.png f2.png f3.png b1.png b2.png b3.png --times 1/30,1/250,1/2000 -o probe.exr
  relightviewer probe stitch --dual d1.jpg d2.jpg d3.jpg --times list.txt -o probe.hdr --lens equisolid
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "images", nargs="*", metavar="FRONT BACK", help="front then back image(s): one each, or P exposures each"
    )
    parser.add_argument("--dual", nargs="+", metavar="FRAME", help="dual-fisheye frame(s), front circle on the left")
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="output lat-long (.hdr, .exr, .png ...)")
    parser.add_argument("--fov", type=float, default=194.0, help="field of view of each lens in degrees (194)")
    parser.add_argument("--lens", choices=("equidistant", "equisolid"), default="equidistant", help="lens model")
    parser.add_argument("--size", type=int, metavar="H", help="output height (width 2H)")
    parser.add_argument(
        "--times", metavar="T1,T2,...|FILE", help="exposure times (seconds, 1/250 style) or an exposure list file"
    )
    parser.add_argument("--method", default="debevec1997", help="HDR merge method (debevec1997, robertson2003)")
    parser.add_argument(
        "--circle", action="append", metavar="CX,CY,R", help="image circle, twice: front then back (frame coordinates)"
    )
    parser.add_argument(
        "--blend", type=float, metavar="DEG", help="blend band width in degrees (default: 80%% of overlap)"
    )
    parser.add_argument(
        "--rim-margin",
        type=float,
        default=2.0,
        metavar="DEG",
        help="degrees inside each circle's rim left out of the blend (default 2)",
    )
    parser.add_argument("--no-refine", action="store_true", help="keep the back lens exactly opposite the front")
    parser.add_argument("--refine-fov", action="store_true", help="also refine the lenses' common field of view")
    parser.add_argument("--no-equalise", action="store_true", help="do not equalise the lenses' colour")
    parser.add_argument(
        "--srgb", action="store_true", help="decode sRGB-encoded LDR input to linear first (single exposures)"
    )
    parser.add_argument("--back-rotate", metavar="YAW,PITCH,ROLL", help="start rotation of the back lens (degrees)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    add_tone_arguments(parser)


#: Options whose flag is not ``--<option>`` (for :class:`~relightviewer.errors.OptionError` messages).
FLAGS = {"rotation": "--back-rotate"}


def run(args) -> int:
    from relightviewer.errors import InputError
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks.ldr_output import tone_from_args
    from relightviewer.tasks.parsing import parse_circle, parse_rotation, parse_times
    from relightviewer.tasks.stitch import StitchOptions, run_stitch

    if args.dual and args.images:
        raise InputError("give either FRONT BACK images or --dual FRAME(s), not both")
    if not args.dual and (len(args.images) < 2 or len(args.images) % 2):
        raise InputError(
            f"give FRONT and BACK images (the same number of exposures each), got {len(args.images)} file(s); "
            "for a dual-fisheye frame use --dual"
        )
    circles = [parse_circle(c) for c in (args.circle or [])]
    if circles and len(circles) != 2:
        raise InputError(f"--circle must be given twice (front, then back), got it {len(circles)} time(s)")
    p = len(args.images) // 2
    options = StitchOptions(
        front=args.images[:p], back=args.images[p:], dual=args.dual or (), output=args.output, fov=args.fov,
        lens=args.lens, size=args.size, times=parse_times(args.times) if args.times else None, method=args.method,
        circles=tuple(circles) or None, blend=args.blend, rim_margin=args.rim_margin, refine=not args.no_refine,
        refine_fov=args.refine_fov, equalise=not args.no_equalise, srgb=args.srgb,
        back_rotation=parse_rotation(args.back_rotate) if args.back_rotate else None, tone=tone_from_args(args),
    )  # fmt: skip
    result = run_stitch(options, ConsoleProgress("probe stitch", enabled=not args.quiet))
    if not args.quiet:
        if result.merged:
            print(f"merged: {result.merged}")
        if result.circle_fits:
            print(f"circle fits: {result.circle_fits}")
        print(result.report.summary())
        out = result.image
        print(f"wrote {args.output} ({out.shape[1]}×{out.shape[0]} lat-long)"
              + (f"; {result.tone.describe()}" if result.tone else ""))
    return 0
