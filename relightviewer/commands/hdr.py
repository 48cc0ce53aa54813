"""``relightviewer hdr response|merge|tonemap ...``: camera response curves, HDR merges of brackets,
and tone-mapped 8-bit pictures of HDR images."""

from __future__ import annotations

import argparse
import warnings

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]

HELP = "HDR from bracketed photos: recover the camera response, merge to .hdr/.exr, tone-map to .png"
DESCRIPTION = """\
Recover a camera's response curve and merge bracketed LDR exposures into an HDR radiance map
(Debevec & Malik 1997 by default; Robertson et al. 2003 with --method robertson2003).

Exposures come from a list file (--times; one 'name seconds' line per image, '1/250'
accepted, '#' comments and extra columns ignored), from the images' EXIF data (exposure time x
aperture x ISO, so a bracket that varies the aperture or ISO merges correctly), or, without
EXIF, from --ev-step STOPS (evenly spaced; the images are ordered by brightness).

Camera RAW and DNG files (.dng .nef .cr2 .cr3 .arw .orf .rw2 .raf ...) are read through rawpy
(LibRaw) as linear 16-bit data: no response recovery is needed.  --raw-wb picks the white
balance (as-shot by default, daylight or none); the radiance is written in linear sRGB.

examples:
  relightviewer hdr response DSC_00*.png --times image_list.txt -o curve.csv --plot curve.png
  relightviewer hdr merge DSC_00*.png --times image_list.txt -o radiance.hdr
  relightviewer hdr merge *.jpg --response curve.csv --align -o radiance.exr
  relightviewer hdr merge memorial*.png --times list.txt --exclude-color 0,0,255 -o memorial.hdr
  relightviewer hdr merge scan_*.png --ev-step 2 -o radiance.hdr
  relightviewer hdr merge IMG_*.CR2 --raw-wb none -o radiance.exr
  relightviewer hdr tonemap radiance.hdr -o radiance.png --op aces --exposure auto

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
translation; --align homography: a homography per exposure, for rotation and tilt, robust to
moving clouds) and crops to the common area.  The default weighting (noise) gives each exposure's
estimate the inverse of its error variance, measured per code on the stack itself; --weights hat
is Debevec's original hat function.  --deghost [STOPS] (after Grosch 2006) leaves out, per pixel,
the exposures whose radiance differs from the middle exposure's by more than STOPS (1) where both
read mid-tone codes: people, leaves or car lights that moved come out as the middle exposure saw
them; the summary counts the pixels (a night street's light trails count too).

examples:
  relightviewer hdr merge taipei/*.png --times taipei/image_list.txt -o taipei.hdr
  relightviewer hdr merge street_*.jpg --align homography --deghost -o street.exr
  relightviewer hdr merge *.png --times list.txt --response curve.csv --grey-patch 100,80,140,120 -o out.exr
"""

TONEMAP_DESCRIPTION = """\
Tone-map a linear HDR image (.hdr, .exr) to an 8-bit picture with the viewer's own tone mappers,
computed exactly as the GPU does (tested equal to +-1 code):

  LDR = clamp(255 * f(H * 2^exposure)^(1/gamma), 0, 255), rounded to the nearest code

f: thesis (= gamma: none, the thesis's equation), reinhard (x/(1+x)), aces (Narkowicz's fit),
agx (AgX-like, desaturates highlights).  --exposure auto (the default) meters the image like the
viewer's auto button: its log-average luminance (the brightest 1 % left out) maps to 0.18.

examples:
  relightviewer hdr tonemap radiance.hdr -o radiance.png
  relightviewer hdr tonemap probe.exr -o probe.jpg --op aces --exposure -3.5 --gamma 2.2
"""


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("images", nargs="+", metavar="IMAGE", help="the bracketed exposures (8- or 16-bit)")
    p.add_argument("--times", metavar="FILE",
                   help="exposure list file ('name seconds' lines); default: EXIF time x aperture x ISO")
    p.add_argument("--ev-step", type=float, default=None, metavar="STOPS",
                   help="without EXIF: the bracket is evenly spaced by STOPS (images ordered by brightness)")
    p.add_argument("--raw-wb", default="as-shot", choices=("as-shot", "daylight", "none"),
                   help="white balance of RAW/DNG files (default as-shot)")
    p.add_argument(
        "--method", default="debevec1997", choices=("debevec1997", "robertson2003"),
        help="response recovery and merge method (default debevec1997)",
    )
    p.add_argument("--mask", metavar="FILE",
                   help="image of the same size: white = sample, black = never sampled (as reflectance --mask)")
    p.add_argument("--invert-mask", action="store_true", help="the mask marks the pixels to leave out")
    p.add_argument(
        "--exclude-color", metavar="R,G,B",
        help="codes never sampled, e.g. 0,0,255 for the blue borders of Debevec's memorial stack",
    )
    p.add_argument("--grey-patch", metavar="X0,Y0,X1,Y1", help="pixel box of a grey object for colour balance")
    p.add_argument("--samples", type=int, default=4096, help="pixels sampled for the response fit (default 4096)")
    p.add_argument("--smoothness", type=float, default=None,
                   help="Debevec smoothness lambda (default: from the bracket spacing, 45 at 1 EV, 136 at 2 EV)")
    p.add_argument("--bins", type=int, default=256, help="code bins for 16-bit input (power of two, default 256)")
    p.add_argument("--align", nargs="?", const="translation", default="none", metavar="{translation,homography}",
                   help="align hand-held exposures first: translation (Ward 2003 MTB; the default of a bare "
                        "--align) or homography (rotation, zoom, tilt: RANSAC on matched blocks, ECC; OpenCV)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="hdr_verb", metavar="VERB")
    p = sub.add_parser("response", help="recover the camera response curve -> CSV", description=RESPONSE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    _common(p)
    p.add_argument("-o", "--output", required=True, metavar="CURVE.csv", help="response curve CSV to write")
    p.add_argument("--plot", metavar="PLOT.png", help="also draw the curve into a PNG")
    p.set_defaults(_hdr_run=_run_response, _leaf_parser=p, _prepare=_prefetch_exposures)
    p = sub.add_parser("merge", help="merge exposures -> .hdr / .exr", description=MERGE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    _common(p)
    p.add_argument("--response", metavar="CURVE.csv", help="use this response curve instead of recovering one")
    p.add_argument("--weights", default=None, choices=("noise", "hat", "gaussian", "uniform"),
                   help="merge weighting (default: noise for debevec1997, gaussian for robertson2003)")
    p.add_argument("--save-response", metavar="CURVE.csv", help="also save the recovered response curve")
    p.add_argument("--deghost", nargs="?", const="1", default=None, metavar="STOPS",
                   help="leave out, per pixel, the exposures whose radiance differs from the middle exposure's by "
                        "more than STOPS (default of a bare --deghost: 1): people, leaves or cars that moved "
                        "between the shots come out as the middle exposure saw them; the count is printed")
    p.add_argument("-o", "--output", required=True, metavar="OUT.hdr|OUT.exr", help="radiance map to write")
    p.set_defaults(_hdr_run=_run_merge, _leaf_parser=p, _prepare=_prefetch_exposures)
    p = sub.add_parser("tonemap", help="tone-map an HDR image -> 8-bit .png/.jpg/.tif",
                       description=TONEMAP_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", metavar="IN", help="linear HDR image (.hdr or .exr)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png", help="8-bit picture to write")
    p.add_argument("--op", default="thesis", metavar="OP",
                   help="tone mapper: thesis (= gamma), reinhard, aces, agx (default thesis)")
    p.add_argument("--exposure", default="auto", metavar="EV|auto",
                   help="stops applied before the tone mapper, or auto (key value 0.18; default)")
    p.add_argument("--gamma", default="2.2", metavar="G", help="display gamma, 0.1 .. 10 (default 2.2)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    p.set_defaults(_hdr_run=_run_tonemap, _leaf_parser=p)
    parser.set_defaults(_hdr_parser=parser)


def _prefetch_exposures(args):
    """What ``hdr merge``/``hdr response`` start before their imports (the cli enters it around
    the command): the exposures decoded in the background while numpy and the HDR code load
    (:func:`relightviewer.imageio.ldr.prefetch_ldr`), and Python's cyclic garbage collector paused
    for the run, restored after (~55 collections, 3-4 % of the process, collect the module objects
    of the imports; the run itself makes arrays, not reference cycles)."""
    import contextlib
    import gc

    from relightviewer.imageio.ldr import prefetch_ldr

    prefetch = prefetch_ldr(args.images)

    @contextlib.contextmanager
    def started():
        enabled = gc.isenabled()
        gc.disable()
        try:
            with prefetch:
                yield
        finally:
            if enabled:
                gc.enable()

    return started()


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


def _deghost_stops(args) -> float | None:
    """``--deghost``'s stops; a bare ``--deghost`` written before the images took the first image
    for its value: that one goes back to the images (and the stops are 1)."""
    if args.deghost is None:
        return None
    try:
        return float(args.deghost)
    except ValueError:
        from pathlib import Path

        if not Path(args.deghost).suffix:
            from relightviewer.errors import OptionError

            raise OptionError(f"{{deghost}} {args.deghost!r}: give the stops an exposure may differ, e.g. 1",
                              deghost="deghosting") from None
        args.images = [args.deghost, *args.images]
        return 1.0


def _bracket(args) -> dict:
    """The common options as keyword arguments of :class:`~relightviewer.tasks.merge.BracketOptions`."""
    from relightviewer.tasks.parsing import parse_ints

    images, align = list(args.images), args.align
    if align not in ("none", "translation", "homography"):
        from pathlib import Path

        if not Path(align).suffix:  # not a file that `--align IMAGE ...` took for its value
            from relightviewer.errors import OptionError

            raise OptionError(f"{{align}} {align!r}: choose translation or homography", align="alignment")
        images, align = [align, *images], "translation"
    return {
        "images": images,
        "times": args.times,
        "method": args.method,
        "mask": args.mask,
        "invert_mask": args.invert_mask,
        "exclude_color": None if args.exclude_color is None else parse_ints(args.exclude_color, 3, "exclude_color",
                                                                            "excluded colour"),
        "grey_patch": None if args.grey_patch is None else parse_ints(args.grey_patch, 4, "grey_patch", "grey patch"),
        "samples": args.samples,
        "smoothness": args.smoothness,
        "bins": args.bins,
        "align": align,
        "ev_step": args.ev_step,
        "raw_wb": args.raw_wb,
    }  # fmt: skip


def _run_response(args) -> int:
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks.merge import ResponseOptions, run_response

    options = ResponseOptions(**_bracket(args), output=args.output, plot=args.plot)
    progress = ConsoleProgress("hdr response", enabled=not args.quiet)
    result = run_response(options, progress)
    curve = result.curve
    for note in result.notes:
        print(note)
    print(f"{args.output}: {curve.n_codes} codes, {curve.info.get('n_samples')} samples, {args.method}; "
          f"curve {curve.monotonicity()}")
    return 0


def _run_merge(args) -> int:
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks.merge import MergeOptions, run_merge

    deghost = _deghost_stops(args)
    options = MergeOptions(**_bracket(args), response=args.response, weights=args.weights, output=args.output,
                           save_response=args.save_response, deghost=deghost)  # fmt: skip
    progress = ConsoleProgress("hdr merge", enabled=not args.quiet)
    task = run_merge(options, progress)
    result = task.merge
    extra = f"; aligned, shifts {result.shifts.tolist()}" if result.shifts is not None else ""
    for note in task.notes:
        print(note)
    curve = "" if "raw" in result.info else f"; curve {result.response.monotonicity()}"
    print(f"{args.output}: {result.summary()}{curve}{extra}")
    return 0


def _number(text: str, option: str, label: str) -> float:
    from relightviewer.errors import OptionError

    try:
        return float(text)
    except ValueError:
        raise OptionError(f"{{{option}}} {text!r}: not a number", **{option: label}) from None


def _run_tonemap(args) -> int:
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks.tonemap import TonemapOptions, run_tonemap

    exposure = "auto" if args.exposure.strip().lower() == "auto" else _number(args.exposure, "exposure", "exposure")
    options = TonemapOptions(input=args.input, output=args.output, op=args.op, exposure=exposure,
                             gamma=_number(args.gamma, "gamma", "gamma"))  # fmt: skip
    progress = ConsoleProgress("hdr tonemap", enabled=not args.quiet)
    result = run_tonemap(options, progress)
    print(f"{args.output}: {result.summary()}")
    return 0
