"""``relightviewer probe stitch``: two 180°+ fisheyes (or a dual-fisheye frame) → one lat-long probe."""

from __future__ import annotations

import argparse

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


def _parse_circle(text: str):
    from relightviewer.errors import InputError

    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or v[2] <= 0:
        raise InputError(f"--circle {text!r}: give CX,CY,R in pixels, e.g. --circle 634,633,630")
    return tuple(v)


def _parse_times(text: str, paths):
    from pathlib import Path

    from relightviewer.errors import InputError
    from relightviewer.hdr.times import parse_time, times_for_files

    if Path(text).is_file():
        return times_for_files(paths, Path(text))
    try:
        times = [parse_time(t) for t in text.split(",") if t.strip()]
    except (ValueError, ZeroDivisionError):
        raise InputError(f"--times {text!r}: not a list of exposure times (e.g. 1/30,1/250) nor a list file") from None
    if len(times) != len(paths):
        raise InputError(f"--times gives {len(times)} exposure times for {len(paths)} exposures per lens")
    return times


def run(args) -> int:
    import numpy as np

    from relightviewer.errors import InputError
    from relightviewer.imageio import check_outputs, read_image, write_image
    from relightviewer.probe.fisheye import BACK_BASE, FisheyeLens, split_dual, stitch_fisheyes
    from relightviewer.probe.fisheye_hdr import merge_dual_exposures, merge_fisheye_exposures
    from relightviewer.probe.rotation import parse_rotation
    from relightviewer.progress import ConsoleProgress

    progress = ConsoleProgress("probe stitch", enabled=not args.quiet)
    if args.dual and args.images:
        raise InputError("give either FRONT BACK images or --dual FRAME(s), not both")
    if not args.dual and (len(args.images) < 2 or len(args.images) % 2):
        raise InputError(
            f"give FRONT and BACK images (the same number of exposures each), got {len(args.images)} file(s); "
            "for a dual-fisheye frame use --dual"
        )
    if args.size is not None and args.size < 2:
        raise InputError(f"--size {args.size}: must be at least 2")
    inputs = list(args.dual or args.images)
    check_outputs([args.output], inputs)
    circles = [_parse_circle(c) for c in (args.circle or [])]
    if circles and len(circles) != 2:
        raise InputError(f"--circle must be given twice (front, then back), got it {len(circles)} time(s)")

    merged_note = ""
    fit_note = ""
    clip = None
    sources = ("given", "given") if circles else ("detected", "detected")
    if args.dual:
        frames = args.dual
        if len(frames) > 1:
            times = _parse_times(args.times, frames) if args.times else None
            res = merge_dual_exposures(frames, times, method=args.method, progress=progress)
            frame = res.radiance
            merged_note = res.summary()
        else:
            frame = read_image(frames[0])
            clip = 0.98
        front_img, back_img, off = split_dual(frame)
        if circles:
            circles[1] = (circles[1][0] - off, circles[1][1], circles[1][2])
        else:
            from relightviewer.probe.fisheye import detect_dual_circles

            (c1, c2), sources, fits = detect_dual_circles(frame, name=str(frames[0]), with_fits=True)
            circles = [c1, (c2[0] - off, c2[1], c2[2])]
            fit_note = "; ".join(
                f"{side} {'no rim found' if fit is None else fit.describe()} -> {src}"
                for side, fit, src in zip(("front (left half)", "back (right half)"), fits, sources)
            )
    else:
        p = len(args.images) // 2
        fronts, backs = args.images[:p], args.images[p:]
        if p > 1:
            times = _parse_times(args.times, fronts) if args.times else None
            front_img, back_img, res = merge_fisheye_exposures(
                fronts, backs, times, method=args.method, progress=progress
            )
            merged_note = res.summary()
        else:
            if args.times:
                raise InputError("--times needs at least two exposures per lens")
            front_img, back_img = read_image(fronts[0]), read_image(backs[0])
            clip = 0.98
    if args.srgb and not merged_note:
        from relightviewer.intrinsic.linearize import srgb_to_linear

        front_img, back_img = srgb_to_linear(front_img), srgb_to_linear(back_img)
        clip = float(srgb_to_linear(np.float32(0.98)))
    front = back = None
    back_rot = BACK_BASE
    if args.back_rotate:
        from relightviewer.probe.rotation import rotation_matrix

        back_rot = BACK_BASE @ rotation_matrix(*parse_rotation(args.back_rotate))
    if circles:
        front = FisheyeLens(*circles[0], fov=args.fov, model=args.lens)
        back = FisheyeLens(*circles[1], fov=args.fov, model=args.lens, rotation=back_rot)
    elif args.back_rotate:
        from relightviewer.probe.fisheye import detect_circle

        back = FisheyeLens(
            *detect_circle(back_img, name="back image"), fov=args.fov, model=args.lens, rotation=back_rot
        )
    out, rep = stitch_fisheyes(
        front_img,
        back_img,
        front,
        back,
        args.size,
        fov=args.fov,
        model=args.lens,
        band=args.blend,
        refine=not args.no_refine,
        refine_fov=args.refine_fov,
        equalise=not args.no_equalise,
        clip=clip,
        rim_margin=args.rim_margin,
        progress=progress,
    )
    if args.dual or not circles:
        rep.circle_sources = tuple(sources)
    write_image(args.output, out)
    if not args.quiet:
        if merged_note:
            print(f"merged: {merged_note}")
        if fit_note:
            print(f"circle fits: {fit_note}")
        print(rep.summary())
        print(f"wrote {args.output} ({out.shape[1]}×{out.shape[0]} lat-long)")
    return 0
