"""``relightviewer reflectance IMAGES... -o reflectance.exr``: Weiss (2001) reflectance maps."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

HELP = "reflectance map (and illumination images) from photos of a wall through a day (Weiss 2001)"

DESCRIPTION = """\
Estimate the reflectance R of a fixed view from N >= 2 photos under changing light (sun
through a day, moving shadows), after Weiss (2001): per colour channel, the per-pixel median
over the photos of the horizontal and vertical derivatives of log I, integrated back by a DCT
Poisson solver.  Shadows that move are voted out by the median; so are passers-by and windows
opened in a minority of the photos.  Optionally writes the illumination images L_t = I_t / R
and maps a wall quadrilateral to a fronto-parallel texture.

Inputs: HDR radiance maps (.hdr/.exr, e.g. from `relightviewer hdr merge`) give an HDR
reflectance texture (shadowed and sunlit parts both keep detail).  LDR photos (PNG/JPEG/TIFF)
are used as codes/255 unless --linearize says otherwise (srgb for camera JPEGs, gamma:G, or a
response curve CSV from `relightviewer hdr response`); their black (code < --min-code) and
clipped (code > --max-code) samples are excluded per channel, as are zeros in HDR inputs and
values >= --max-value.

Normalisation (R is known only up to one constant per channel):
  percentile  (default) illumination grey on average (R keeps the photos' colour), then the
              --percentile-th percentile of R's luminance = --albedo
  white       each channel's --percentile-th percentile = --albedo (neutral highlights)
  input       R in the units of the inputs (illumination images have geometric mean 1)
  none        log R has zero mean per channel

Rectification: --rectify X1,Y1,X2,Y2,X3,Y3,X4,Y4 gives the wall's corners in the photo in the
order top-left, top-right, bottom-right, bottom-left (pixel coordinates, origin at the top-left
corner of the image, x right, y down).  They map to the corners of a --size WxH texture
(default: the quadrilateral's mean edge lengths), area-filtered where the wall is minified.
R and L_t are estimated in the photo's frame, then warped (so the rectified L_t times the
rectified R reproduces the rectified photo up to the filtering).  LDR outputs (.png/.tif) hold
the linear values clipped to [0, 1], not sRGB-encoded; use .exr for a faithful texture.

examples:
  relightviewer reflectance day/*.exr -o wall_reflectance.exr
  relightviewer reflectance day/*.jpg --linearize srgb -o refl.exr --illumination-dir illum/
  relightviewer reflectance day/ --rectify 102,80,1830,40,1870,1290,60,1240 --size 2048x1536 \\
      --mask tree_mask.png --invert-mask -o wall.exr
  relightviewer reflectance shots/*.png --linearize curve.csv --normalize white --albedo 0.9 -o r.exr
"""

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("images", nargs="+", metavar="IMAGE", help="photos (or folders of photos) of one fixed view")
    parser.add_argument("-o", "--output", required=True, help="reflectance file (.exr, .hdr; .png/.tif clip to [0, 1])")
    parser.add_argument(
        "--illumination-dir",
        metavar="DIR",
        help="also write L_t = I_t / R for every input as DIR/<name>_illum.exr (.hdr when -o is .hdr)",
    )
    parser.add_argument("--rectify", metavar="X1,Y1,...,X4,Y4", help="wall corners TL,TR,BR,BL in the photo")
    parser.add_argument("--size", metavar="WxH", help="texture size for --rectify (default from the corners)")
    parser.add_argument("--samples", type=int, metavar="N", help="rectify: N x N samples per texel (default: adaptive)")
    parser.add_argument("--mask", metavar="FILE", help="image of the pixels to use (white = use, black = ignore)")
    parser.add_argument("--invert-mask", action="store_true", help="the mask marks the pixels to IGNORE")
    parser.add_argument(
        "--linearize",
        default="none",
        metavar="SPEC",
        help="LDR inputs: none (default), srgb, gamma:G, or a response curve CSV (z,g_r,g_g,g_b)",
    )
    parser.add_argument("--gamma", type=float, metavar="G", help="shorthand for --linearize gamma:G (LDR codes ** G)")
    parser.add_argument(
        "--normalize", default="percentile", choices=("percentile", "white", "input", "none"), help="scale rule"
    )
    parser.add_argument("--albedo", type=float, default=0.8, help="reflectance at the --percentile (default 0.8)")
    parser.add_argument("--percentile", type=float, default=99.0, help="percentile for the scale rule (default 99)")
    parser.add_argument(
        "--method",
        default="weiss2001",
        choices=("weiss2001", "median", "max"),
        help="estimator (baselines for comparison)",
    )
    parser.add_argument("--min-code", type=int, default=1, help="LDR: codes below this are excluded (default 1)")
    parser.add_argument(
        "--max-code", type=int, help="LDR: codes above this are excluded (default: the top code minus 1)"
    )
    parser.add_argument("--max-value", type=float, help="HDR: values at or above this are excluded (default: none)")
    parser.add_argument("--half", action="store_true", help="EXR outputs as float16 (default float32)")
    parser.add_argument("--workers", type=int, help="threads (default: all CPUs)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")


#: Options whose flag is not ``--<option>`` (for :class:`~relightviewer.errors.OptionError` messages).
FLAGS = {"corners": "--rectify"}


def run(args) -> int:
    import numpy as np

    from relightviewer.errors import InputError
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks.parsing import parse_corners, parse_linearize, parse_size
    from relightviewer.tasks.reflectance import ReflectanceOptions, run_reflectance

    start = time.perf_counter()
    if args.size and not args.rectify:
        raise InputError("--size is the texture size of --rectify; give --rectify X1,Y1,...,X4,Y4 too")
    if args.gamma is not None:
        if args.linearize not in (None, "none"):
            raise InputError(f"give either --gamma or --linearize, not both (--linearize {args.linearize})")
        lin = parse_linearize(f"gamma:{args.gamma}")
    else:
        lin = parse_linearize(args.linearize)
    options = ReflectanceOptions(
        args.images, linearize=lin, mask=args.mask, invert_mask=args.invert_mask, normalize=args.normalize,
        albedo=args.albedo, percentile=args.percentile, method=args.method, min_code=args.min_code,
        max_code=args.max_code, max_value=args.max_value,
        corners=parse_corners(args.rectify) if args.rectify else None,
        size=parse_size(args.size) if args.size else None, samples=args.samples, output=Path(args.output),
        illumination_dir=args.illumination_dir, half=args.half, workers=args.workers,
    )  # fmt: skip
    result = run_reflectance(options, ConsoleProgress("reflectance", enabled=not args.quiet))
    if not args.quiet:
        uncovered = int(np.count_nonzero(result.estimate.coverage == 0))
        h, w = result.reflectance.shape[:2]
        n_illum = len(result.written) - 1
        print(
            f"{args.output}: {w}x{h} reflectance from {len(result.paths)} {result.kind.upper()} images "
            f"({args.method}, normalise {args.normalize}"
            + (f", albedo {args.albedo} at p{args.percentile:g}" if args.normalize in ("percentile", "white") else "")
            + f"); {uncovered} pixel(s) without a usable sample were filled; "
            + (f"{n_illum} illumination images in {args.illumination_dir}; " if args.illumination_dir else "")
            + f"{time.perf_counter() - start:.2f} s"
        )
    return 0
