"""``relightviewer hdr response|merge ...``: camera response curves and HDR merges of brackets."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]

HELP = "HDR from bracketed photos: recover the camera response, merge to .hdr/.exr"
DESCRIPTION = """\
Recover a camera's response curve and merge bracketed LDR exposures into an HDR radiance map
(Debevec & Malik 1997 by default; Robertson et al. 2003 with --method robertson2003).

Exposure times come from a list file (--times; one 'name seconds' line per image, '1/250'
accepted, '#' comments and extra columns ignored) or from the images' EXIF data.

examples:
  relightviewer hdr response DSC_00*.png --times image_list.txt -o curve.csv --plot curve.png
  relightviewer hdr merge DSC_00*.png --times image_list.txt -o radiance.hdr
  relightviewer hdr merge *.jpg --response curve.csv --align -o radiance.exr
  relightviewer hdr merge memorial*.png --times list.txt --exclude-color 0,0,255 -o memorial.hdr

Run `relightviewer hdr VERB --help` for each verb.
"""

RESPONSE_DESCRIPTION = """\
Recover the camera's log response g(z) for R, G and B from a bracket and save it as CSV
(columns z,g_r,g_g,g_b; z = code, or bin centre for 16-bit input).  Prints a monotonicity check.

The fit samples pixels spread over the image and the brightness range, preferring flat regions;
--mask and --exclude-color keep pixels out of it.  Colour balance: neutral (equal response at the
middle code) unless --grey-patch names a grey object.

examples:
  relightviewer hdr response taipei/*.png --times taipei/image_list.txt -o curve.csv
  relightviewer hdr response *.tif --bins 1024 --samples 20000 -o curve16.csv --plot curve16.png
"""

MERGE_DESCRIPTION = """\
Merge a bracket into a linear HDR radiance map (.hdr Radiance RGBE or .exr OpenEXR), recovering
the response first unless --response gives a CSV curve.  Pixels clipped white in every exposure
take the shortest exposure's value, pixels black in every exposure the longest's; both are
counted in the summary.  --align registers hand-held brackets (Ward's median threshold bitmaps,
translation) and crops to the common area.  The default weighting (noise) gives each exposure's
estimate the inverse of its error variance, measured per code on the stack itself; --weights hat
is Debevec's original hat function.

examples:
  relightviewer hdr merge taipei/*.png --times taipei/image_list.txt -o taipei.hdr
  relightviewer hdr merge *.png --times list.txt --response curve.csv --grey-patch 100,80,140,120 -o out.exr
"""


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("images", nargs="+", metavar="IMAGE", help="the bracketed exposures (8- or 16-bit)")
    p.add_argument("--times", metavar="FILE", help="exposure list file ('name seconds' lines); default: EXIF")
    p.add_argument(
        "--method", default="debevec1997", choices=("debevec1997", "robertson2003"),
        help="response recovery and merge method (default debevec1997)",
    )
    p.add_argument("--mask", metavar="FILE", help="image of the same size; non-black pixels are never sampled")
    p.add_argument(
        "--exclude-color", metavar="R,G,B",
        help="codes never sampled, e.g. 0,0,255 for the blue borders of Debevec's memorial stack",
    )
    p.add_argument("--grey-patch", metavar="X0,Y0,X1,Y1", help="pixel box of a grey object for colour balance")
    p.add_argument("--samples", type=int, default=4096, help="pixels sampled for the response fit (default 4096)")
    p.add_argument("--smoothness", type=float, default=None, help="Debevec smoothness lambda (default 10)")
    p.add_argument("--bins", type=int, default=256, help="code bins for 16-bit input (power of two, default 256)")
    p.add_argument("--align", action="store_true", help="align hand-held exposures first (Ward 2003 MTB)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="hdr_verb", metavar="VERB")
    p = sub.add_parser("response", help="recover the camera response curve -> CSV", description=RESPONSE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    _common(p)
    p.add_argument("-o", "--output", required=True, metavar="CURVE.csv", help="response curve CSV to write")
    p.add_argument("--plot", metavar="PLOT.png", help="also draw the curve into a PNG")
    p.set_defaults(_hdr_run=_run_response)
    p = sub.add_parser("merge", help="merge exposures -> .hdr / .exr", description=MERGE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    _common(p)
    p.add_argument("--response", metavar="CURVE.csv", help="use this response curve instead of recovering one")
    p.add_argument("--weights", default=None, choices=("noise", "hat", "gaussian", "uniform"),
                   help="merge weighting (default: noise for debevec1997, gaussian for robertson2003)")
    p.add_argument("--save-response", metavar="CURVE.csv", help="also save the recovered response curve")
    p.add_argument("-o", "--output", required=True, metavar="OUT.hdr|OUT.exr", help="radiance map to write")
    p.set_defaults(_hdr_run=_run_merge)
    parser.set_defaults(_hdr_parser=parser)


def run(args) -> int:
    if not getattr(args, "hdr_verb", None):
        args._hdr_parser.print_help()
        return 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            return int(args._hdr_run(args) or 0)
        finally:
            import sys

            from relightviewer.hdr import HdrWarning

            for w in caught:
                if issubclass(w.category, HdrWarning):
                    print(f"relightviewer hdr: warning: {w.message}", file=sys.stderr)


def _ints(text: str | None, n: int, what: str):
    from relightviewer.errors import InputError

    if text is None:
        return None
    try:
        vals = [int(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise InputError(f"{what} needs {n} integers separated by commas, got {text!r}") from None
    if len(vals) != n:
        raise InputError(f"{what} needs {n} integers separated by commas, got {text!r}")
    return vals


def _load(args, progress):
    """(stack, mask, exclude colour, grey patch) from the common options."""
    import numpy as np

    from relightviewer.errors import InputError, ShapeMismatchError
    from relightviewer.hdr import as_stack, times_for_files
    from relightviewer.imageio import read_image, read_ldr
    from relightviewer.progress import report

    paths = [Path(p) for p in args.images]
    if len(paths) < 2:
        raise InputError(f"{paths[0]}: an HDR merge needs at least two exposures, got one")
    if args.samples < 10:
        raise InputError(f"--samples must be at least 10, got {args.samples}")
    if args.smoothness is not None and not args.smoothness >= 0:
        raise InputError(f"--smoothness must be zero or positive, got {args.smoothness}")
    if args.times is not None and not Path(args.times).is_file():
        raise InputError(f"{args.times}: no such exposure list file")
    exclude = _ints(args.exclude_color, 3, "--exclude-color")
    patch = _ints(args.grey_patch, 4, "--grey-patch")
    images = []
    for k, p in enumerate(paths):
        report(progress, 0.2 * k / len(paths), f"reading {p.name}")
        images.append(read_ldr(p))
    times = times_for_files(paths, args.times, [im.exposure_time for im in images])
    stack = as_stack(images, times, names=[str(p) for p in paths])
    mask = None
    if args.mask:
        m = read_image(args.mask)
        if m.shape[:2] != stack.shape:
            raise ShapeMismatchError(
                f"{args.mask}: mask is {m.shape[1]}x{m.shape[0]} but the images are {stack.shape[1]}x{stack.shape[0]}"
            )
        mask = np.max(m, axis=2) > 0.5
    return stack, mask, exclude, patch


def _options(args) -> dict:
    from relightviewer.hdr.debevec1997 import DEFAULT_SMOOTHNESS

    return {
        "n_samples": args.samples,
        "smoothness": DEFAULT_SMOOTHNESS if args.smoothness is None else args.smoothness,
        "n_bins": args.bins,
    }


def _run_response(args) -> int:
    from relightviewer.errors import InputError
    from relightviewer.hdr import plot_response, recover_response, save_response_csv
    from relightviewer.imageio import check_outputs
    from relightviewer.progress import ConsoleProgress

    if Path(args.output).suffix.lower() != ".csv":
        raise InputError(f"{args.output}: the response curve is written as .csv")
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        raise InputError(f"{args.plot}: the plot is written as .png")
    check_outputs([args.output, args.plot], [*args.images, args.times, args.mask])
    progress = ConsoleProgress("hdr response", enabled=not args.quiet)
    stack, mask, exclude, patch = _load(args, progress)
    curve = recover_response(stack, method=args.method, mask=mask, exclude_color=exclude, grey_patch=patch,
                             align=args.align, progress=lambda f, m: progress(0.2 + 0.8 * f, m), **_options(args))
    save_response_csv(args.output, curve)
    if args.plot:
        plot_response(args.plot, curve)
    mono = curve.monotonicity()
    print(f"{args.output}: {curve.n_codes} codes, {curve.info.get('n_samples')} samples, {args.method}; "
          f"curve {mono}")
    return 0


def _run_merge(args) -> int:
    from relightviewer.errors import InputError
    from relightviewer.hdr import load_response_csv, merge_exposures, save_response_csv
    from relightviewer.imageio import check_outputs, write_image
    from relightviewer.progress import ConsoleProgress

    suffix = Path(args.output).suffix.lower()
    if suffix not in (".hdr", ".pic", ".exr"):
        raise InputError(f"{args.output}: write the radiance map as .hdr or .exr, not {suffix or 'no suffix'}")
    if args.save_response and Path(args.save_response).suffix.lower() != ".csv":
        raise InputError(f"{args.save_response}: the response curve is written as .csv")
    if args.response and args.save_response:
        raise InputError("--save-response saves a recovered curve; it cannot be combined with --response")
    check_outputs([args.output, args.save_response], [*args.images, args.times, args.mask, args.response])
    response = load_response_csv(args.response) if args.response else None
    progress = ConsoleProgress("hdr merge", enabled=not args.quiet)
    stack, mask, exclude, patch = _load(args, progress)
    opts = _options(args) if response is None else {}
    result = merge_exposures(stack, method=args.method, response=response, weights=args.weights, align=args.align,
                             mask=mask, exclude_color=exclude, grey_patch=patch,
                             progress=lambda f, m: progress(0.2 + 0.75 * f, m), **opts)
    write_image(args.output, result.radiance)
    progress(1.0, "written")
    if args.save_response:
        save_response_csv(args.save_response, result.response)
    extra = f"; aligned, shifts {result.shifts.tolist()}" if result.shifts is not None else ""
    print(f"{args.output}: {result.summary()}; curve {result.response.monotonicity()}{extra}")
    return 0
