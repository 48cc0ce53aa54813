"""``relightviewer probe blend``: mix two light probes with a weight, and their diffuse probes by linearity."""

from __future__ import annotations

import argparse

from relightviewer.tasks.ldr_output import add_tone_arguments

HELP = "mix two light probes with a weight (e.g. sunny + overcast = hazy), with the blend's diffuse probe"
DESCRIPTION = """\
Blend two light probes pixel by pixel: OUT = (1 - W)·A + W·B, so --weight 0 gives A and 1 gives
B.  A sunny and an overcast probe blended give a hazy sky (the sun dimmed, the sky brighter), a
physically meaningful mix because radiance adds.  Probes of different sizes are resampled to
the larger one (a sun's power is conserved); any layout `probe convert` reads is accepted and
the output is a lat-long (.hdr or .exr; values above 65504 survive, as a real sun needs; a
.png/.jpg/.tif is a tone-mapped picture, each output metered on its own unless --exposure is
given: see the 8-bit options below).

Irradiance is linear in radiance, so the diffuse probe of the blend IS the blend of the
diffuse probes — nothing is recomputed:

  --sh-out FILE.json       SH coefficients of the blend = the blend of A's and B's projections
                           (same format as `probe diffuse --sh-out`; --window is applied after
                           blending, which is what a coefficient-dependent window needs).
  --diffuse-out D          the blend's irradiance map: evaluated from the blended coefficients
                           (--method sh, default), by exact summation over the blended probe
                           (--method exact), or, with --diffuse-from DA DB, the blend of two
                           diffuse probes you already have (from `probe diffuse`).
  --sh-from JA JB          blend two coefficient files you already have instead of projecting.

examples:
  relightviewer probe blend sunny.hdr overcast.hdr --weight 0.4 -o hazy.hdr
  relightviewer probe blend sunny.hdr overcast.hdr --weight 0.4 -o hazy.hdr --diffuse-out hazy_e.hdr --sh-out hazy.json
  relightviewer probe blend a.hdr b.hdr --weight 0.5 -o ab.exr --diffuse-out ab_e.exr --diffuse-from a_e.exr b_e.exr
"""

FROM_CHOICES = ("latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "faces")


def _weight(text: str) -> float:
    try:
        w = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= w <= 1.0:  # also NaN
        raise argparse.ArgumentTypeError(f"{text} is outside [0, 1] (0 = probe A, 1 = probe B)")
    return w


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("a", metavar="A", help="first light probe (weight 1 - W)")
    parser.add_argument("b", metavar="B", help="second light probe (weight W)")
    parser.add_argument("-w", "--weight", type=_weight, required=True, metavar="W",
                        help="weight of B in [0, 1] (0 = A, 1 = B)")
    parser.add_argument("-o", "--output", metavar="OUT", help="the blended probe (lat-long .hdr or .exr)")
    parser.add_argument("--diffuse-out", metavar="D", help="the blend's diffuse (irradiance) probe, lat-long")
    parser.add_argument("--sh-out", metavar="JSON", help="the blend's SH coefficients (for the shader)")
    parser.add_argument("--diffuse-from", nargs=2, metavar=("DA", "DB"),
                        help="blend these diffuse probes of A and B for --diffuse-out (no recomputation)")
    parser.add_argument("--sh-from", nargs=2, metavar=("JA", "JB"),
                        help="blend these SH coefficient files of A and B for --sh-out (no projection)")
    parser.add_argument("--method", choices=("sh", "exact"), default="sh",
                        help="--diffuse-out without --diffuse-from: sh (from the blended coefficients, default) "
                             "or exact (summation over the blended probe, slower)")
    parser.add_argument("--order", type=int, default=2, help="SH order (default 2 = 9 coefficients)")
    parser.add_argument("--window", choices=("none", "hann", "lanczos", "dering"), default="none",
                        help="SH window applied to the blended coefficients (default none)")
    parser.add_argument("--size", type=int, default=64, metavar="N",
                        help="--diffuse-out height (default 64: a 128x64 lat-long)")
    parser.add_argument("--from-a", dest="src_a", choices=FROM_CHOICES, help="layout of A (default: detected)")
    parser.add_argument("--from-b", dest="src_b", choices=FROM_CHOICES, help="layout of B (default: detected)")
    parser.add_argument("--half", action="store_true", help="write .exr as float16 (clamps above 65504)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    add_tone_arguments(parser)


def _latlong(path, layout, progress, label):
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import read_probe

    image, found = read_probe(path, layout)
    if found == "latlong":
        return image
    return convert_probe(image, found, "latlong", progress=lambda f, m: progress(f, f"{label}: {m}"))


def _read_map(path, label: str):
    from relightviewer.errors import ShapeMismatchError
    from relightviewer.imageio import read_image

    image = read_image(path)
    if image.ndim != 3 or image.shape[1] != 2 * image.shape[0]:
        raise ShapeMismatchError(f"{path}: --diffuse-from {label} must be a lat-long diffuse probe (2:1), "
                                 f"got {image.shape[1]}x{image.shape[0]}")
    return image


def _read_coeffs(path, order: int):
    from relightviewer.diffuse.sh import read_sh_json
    from relightviewer.errors import ShapeMismatchError

    doc = read_sh_json(path)
    if "radiance" not in doc:
        raise ShapeMismatchError(f"{path}: the file holds no 'radiance' coefficients to blend")
    coeffs = doc["radiance"]
    if coeffs.shape[0] != (order + 1) ** 2:
        raise ShapeMismatchError(f"{path}: holds order-{int(round(coeffs.shape[0] ** 0.5)) - 1} coefficients, "
                                 f"but --order is {order}")
    return coeffs


#: Options whose flag is not ``--<option>`` (for :class:`~relightviewer.errors.OptionError` messages).
FLAGS = {"layout": "--from-a/--from-b"}


def run(args) -> int:
    import numpy as np

    from relightviewer.diffuse import compute_irradiance, sh_project, write_sh_json
    from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_irradiance_map
    from relightviewer.errors import InputError
    from relightviewer.imageio import check_image_outputs, check_outputs
    from relightviewer.lighting.blend import blend_irradiance, blend_irradiance_maps, blend_probes
    from relightviewer.probe.io import probe_input_paths, write_probe
    from relightviewer.progress import ConsoleProgress, sub_range
    from relightviewer.tasks._common import check_int, check_size_budget
    from relightviewer.tasks.diffuse import MAX_ORDER
    from relightviewer.tasks.ldr_output import tone_from_args, tonemap_output

    if not (args.output or args.diffuse_out or args.sh_out):
        raise InputError("nothing to write: give -o OUT (the blend), --diffuse-out D and/or --sh-out FILE.json")
    if args.size < 1:
        raise InputError(f"--size {args.size}: must be a positive number of pixels")
    if args.diffuse_out:
        check_size_budget(args.size, "latlong")
    check_int(args.order, "order", "SH order", minimum=0, maximum=MAX_ORDER,
              problem=f"must be an integer in 0..{MAX_ORDER}")
    if args.diffuse_from and not args.diffuse_out:
        raise InputError("--diffuse-from needs --diffuse-out (where the blended diffuse probe goes)")
    if args.sh_from and not (args.sh_out or (args.diffuse_out and args.method == "sh" and not args.diffuse_from)):
        raise InputError("--sh-from needs --sh-out or an SH --diffuse-out (where the blended coefficients go)")
    if args.diffuse_from and args.method == "exact":
        raise InputError("--diffuse-from blends existing diffuse probes; --method exact would recompute: give one")
    outputs = [args.output, args.diffuse_out, args.sh_out]
    inputs = probe_input_paths(args.a) + probe_input_paths(args.b) + list(args.diffuse_from or []) + \
        list(args.sh_from or [])
    check_outputs(outputs, inputs)  # all of them before any work: two on one file, missing folders ...
    check_image_outputs([args.output, args.diffuse_out])
    tone = tone_from_args(args)
    given = None  # coefficient files are read before any work, so a bad one costs none
    if args.sh_from:
        given = [_read_coeffs(args.sh_from[0], args.order), _read_coeffs(args.sh_from[1], args.order)]

    progress = ConsoleProgress("probe blend", enabled=not args.quiet)
    say = (lambda text: None) if args.quiet else print
    w = args.weight
    window = None if args.window == "none" else args.window
    options = {"half": True} if args.half else {}

    map_from_sh = bool(args.diffuse_out and not args.diffuse_from and args.method == "sh")
    need_probes = bool(args.output or (args.sh_out and not args.sh_from) or
                       (args.diffuse_out and not args.diffuse_from and not (map_from_sh and args.sh_from)))
    blended = None
    if need_probes:
        progress(0.0, "reading A")
        a = _latlong(args.a, args.src_a, sub_range(progress, 0.0, 0.2), "A")
        progress(0.2, "reading B")
        b = _latlong(args.b, args.src_b, sub_range(progress, 0.2, 0.4), "B")
        if a.shape != b.shape:
            say(f"probe blend: A is {a.shape[1]}x{a.shape[0]}, B is {b.shape[1]}x{b.shape[0]}; "
                "resampling the smaller to the larger")
        blended = blend_probes(a, b, w, progress=sub_range(progress, 0.4, 0.6))
        if args.output:
            data, applied = tonemap_output(args.output, blended, tone)
            write_probe(args.output, data, "latlong", **(options if str(args.output).lower().endswith(".exr") else {}))
            say(f"probe blend: wrote {args.output} ({blended.shape[1]}x{blended.shape[0]}, "
                f"{100 * (1 - w):.1f} % A + {100 * w:.1f} % B)" + (f"; {applied.describe()}" if applied else ""))

    coeffs = None
    if args.sh_out or map_from_sh:
        progress(0.6, "SH coefficients")
        if args.sh_from:
            coeffs = blend_irradiance(given[0], given[1], w)
            how = f"blend of {args.sh_from[0]} and {args.sh_from[1]}"
        else:
            coeffs = blend_irradiance(sh_project(a, args.order), sh_project(b, args.order), w)
            how = "blend of the projections of A and B"
        if args.sh_out:
            doc = write_sh_json(args.sh_out, coeffs, window, source={
                "blend": {"a": str(args.a), "b": str(args.b), "weight": w}, "coefficients": how,
            })
            say(f"probe blend: wrote {doc['count']} SH coefficients ({how}, window {doc['window']}) to {args.sh_out}")

    if args.diffuse_out:
        progress(0.7, "diffuse probe")
        if args.diffuse_from:
            e = blend_irradiance_maps(_read_map(args.diffuse_from[0], "DA"), _read_map(args.diffuse_from[1], "DB"), w)
            how = f"blend of {args.diffuse_from[0]} and {args.diffuse_from[1]}"
        elif args.method == "sh":
            e = sh_irradiance_map(sh_irradiance_coeffs(coeffs, window), "latlong", args.size)
            how = f"SH order {args.order} from the blended coefficients"
        else:
            result = compute_irradiance(blended, "exact", size=args.size,
                                        progress=sub_range(progress, 0.7, 1.0))
            e = result.map
            how = "exact summation over the blended probe"
        data, applied = tonemap_output(args.diffuse_out, np.maximum(e, 0.0), tone)
        write_probe(args.diffuse_out, data, "latlong",
                    **(options if str(args.diffuse_out).lower().endswith(".exr") else {}))
        say(f"probe blend: wrote {args.diffuse_out} ({how})" + (f"; {applied.describe()}" if applied else ""))
    progress(1.0, "done")
    return 0
