"""``relightviewer probe mirrorball``: one or two mirror-ball photos → a lat-long probe."""

from __future__ import annotations

import argparse

from relightviewer.tasks.ldr_output import add_tone_arguments

HELP = "mirror (chrome) ball photo(s) → lat-long probe, blind spot masked; two views 90° apart combined"
DESCRIPTION = """\
Turn photographs of a mirror ball into a lat-long light probe.

Each BALL is a crop whose inscribed disk is the ball (or give --circle CX,CY,R per photo to crop
it), seen from the camera along -Z: its centre reflects the camera, its rim the region behind
the ball.  That region is squeezed into a thin ring at the rim and is poorly sampled: the command
reports it and writes the sampling weight with --weight-out (0 = masked).

With two views (the second taken after walking --angle degrees around the ball to your right,
90 is best), each view's blind spot and camera reflection are filled from the other view, after
equalising their exposure.  One view keeps its smeared estimate in the blind spot unless
--fill black.

examples:
  relightviewer probe mirrorball ball.hdr -o probe.hdr --weight-out blind.png
  relightviewer probe mirrorball ball_0.hdr ball_90.hdr --angle 90 -o probe.exr --size 512
  relightviewer probe mirrorball photo.jpg --circle 812,604,210 -o probe.png

An 8-bit OUT (.png, .jpg, .tif) is tone-mapped (default Reinhard, auto exposure; see the 8-bit
options) and the exposure is printed; --weight-out is data (0..1) and written as it is.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("balls", nargs="+", metavar="BALL", help="one or two mirror-ball images")
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="output lat-long (.hdr, .exr, .png ...)")
    parser.add_argument("--angle", type=float, default=90.0, help="degrees between the two views (to the right; 90)")
    parser.add_argument("--size", type=int, metavar="H", help="output height (width 2H); default: half the ball size")
    parser.add_argument(
        "--circle", action="append", metavar="CX,CY,R", help="ball circle in the photo (once per BALL) to crop it"
    )
    parser.add_argument(
        "--blind", type=float, default=None, metavar="DEG", help="half-angle of the blind cone behind the ball (30)"
    )
    parser.add_argument(
        "--camera",
        type=float,
        default=None,
        metavar="DEG",
        help="half-angle of the camera's reflection (two views: 10)",
    )
    parser.add_argument("--fill", choices=("keep", "black"), default="keep", help="one view: blind-spot pixels")
    parser.add_argument("--weight-out", metavar="FILE", help="also write the sampling weight (0 = masked) as an image")
    parser.add_argument("--no-equalise", action="store_true", help="two views: do not equalise their exposure")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    add_tone_arguments(parser)


def run(args) -> int:
    import numpy as np

    from relightviewer.errors import InputError
    from relightviewer.imageio import check_image_outputs, check_outputs, read_image, write_image
    from relightviewer.probe.mirrorball import (
        DEFAULT_BLIND_DEG,
        DEFAULT_CAMERA_DEG,
        combine_mirrorballs,
        crop_ball,
        mirrorball_probe,
    )
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks._common import check_size_budget
    from relightviewer.tasks.ldr_output import tone_from_args, tonemap_output
    from relightviewer.tasks.parsing import parse_circle

    if len(args.balls) > 2:
        raise InputError(f"give one or two mirror-ball images, not {len(args.balls)}")
    if args.size is not None and args.size < 1:
        raise InputError(f"--size {args.size}: must be a positive number of pixels")
    check_size_budget(args.size, "latlong")
    check_outputs([args.output, args.weight_out], args.balls)
    check_image_outputs([args.output, args.weight_out])
    tone = tone_from_args(args)
    if args.circle and len(args.circle) != len(args.balls):
        raise InputError(f"give --circle once per ball image ({len(args.balls)}), got {len(args.circle)}")
    balls = []
    for i, path in enumerate(args.balls):
        img = read_image(path)
        if args.circle:
            img = crop_ball(img, *parse_circle(args.circle[i]))
        elif img.shape[0] != img.shape[1]:
            raise InputError(
                f"{path}: {img.shape[1]}×{img.shape[0]} is not a square ball crop; crop it or give --circle CX,CY,R"
            )
        balls.append(img)
    progress = ConsoleProgress("probe mirrorball", enabled=not args.quiet)
    blind = DEFAULT_BLIND_DEG if args.blind is None else args.blind
    if len(balls) == 1:
        camera = 0.0 if args.camera is None else args.camera
        out, weight, rep = mirrorball_probe(
            balls[0], args.size, blind_deg=blind, camera_deg=camera, fill=args.fill, progress=progress
        )
    else:
        camera = DEFAULT_CAMERA_DEG if args.camera is None else args.camera
        out, weight, rep = combine_mirrorballs(
            balls[0],
            balls[1],
            args.angle,
            args.size,
            blind_deg=blind,
            camera_deg=camera,
            equalise=not args.no_equalise,
            progress=progress,
        )
    data, applied = tonemap_output(args.output, out, tone)
    write_image(args.output, data)
    if args.weight_out:
        w = np.clip(weight, 0.0, 1.0).astype(np.float32)
        write_image(args.weight_out, np.repeat(w[..., None], 3, axis=-1))
    if not args.quiet:
        print(rep.summary())
        print(f"wrote {args.output} ({out.shape[1]}×{out.shape[0]} lat-long)"
              + (f"; {applied.describe()}" if applied else ""))
    return 0
