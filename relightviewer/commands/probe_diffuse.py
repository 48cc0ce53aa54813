"""``relightviewer probe diffuse``: the irradiance (diffuse) probe of a light probe."""

from __future__ import annotations

import argparse

HELP = "diffuse (irradiance) probe of a light probe: spherical harmonics, exact summation or auto"
DESCRIPTION = """\
Compute the irradiance E(n) = ∫ L(ω) max(0, n·ω) dω of a light probe for every normal n: the
light a diffuse surface facing n receives (radiance 1 everywhere gives E = π; a surface of
albedo a reflects a·E/π).  Three methods trade speed for accuracy:

  sh      spherical harmonics (Ramamoorthi & Hanrahan 2001), --order 2 = 9 coefficients;
          ~5 ms for a 1024x512 probe; on sunless skies mean error 1-3 %, max 4-14 %, but a
          sun rings: tens of % off and negative lobes (--window hann|lanczos|dering damps
          them at some cost in accuracy; the output is always clamped at 0).
  exact   direct summation over the probe's pixels: the reference (~1 s for 1024x512).
          --source-height N sums over an area-downsampled source of N rows: at 32 rows
          ~35 ms, mean error < 0.06 %, max < 0.4 % on the shared probes, suns included.
  auto    measures sh orders 1, 2, 4 and small exact sources against an exact reference on a
          coarse copy of this probe, then runs the cheapest one within --tolerance (default
          max 1 % and mean 0.1 % of the mean irradiance) and says what it chose.  (default)

Output layouts: latlong (SIZE x 2·SIZE), cube faces (--to faces, six files NAME_px ...),
cross-h, cross-v, strip (faces of SIZE), angular, mirrorball (2·SIZE square).  Irradiance is
smooth: SIZE 32–64 is plenty.  Maps are float32; write .hdr or .exr (not --half) so a sun's
irradiance survives.

--sh-out FILE.json writes the order-N SH coefficients of the probe (whatever --method says) in
the JSON format of relightviewer.diffuse.sh: "glsl" holds 9 RGB values for the shader function
sh9Irradiance(n, c) that the file also carries.

examples:
  relightviewer probe diffuse park.hdr -o park_diffuse.hdr
  relightviewer probe diffuse park.hdr --method sh --order 2 --window dering -o e.hdr --sh-out park_sh.json
  relightviewer probe diffuse park.hdr --method exact --source-height 64 --size 32 -o e.exr
  relightviewer probe diffuse park.hdr --method exact -o e_reference.hdr      (slow: full resolution)
  relightviewer probe diffuse sky_cross.exr --to faces --size 32 -o sky_e.hdr  (sky_e_px.hdr ...)
"""

TO_CHOICES = ("latlong", "faces", "cross-h", "cross-v", "strip", "angular", "mirrorball")
FROM_CHOICES = ("latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "faces")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="IN", help="light probe (any layout `probe convert` reads)")
    parser.add_argument("-o", "--output", metavar="OUT", help="irradiance map (.hdr or .exr)")
    parser.add_argument("--from", dest="src", choices=FROM_CHOICES, help="input layout (default: detected)")
    parser.add_argument("--method", choices=("auto", "sh", "exact"), default="auto", help="default: auto")
    parser.add_argument("--order", type=int, default=2, help="SH order (bands 0..ORDER; default 2 = 9 coefficients)")
    parser.add_argument(
        "--window", choices=("none", "hann", "lanczos", "dering"), default="none",
        help="SH deringing window (default none; dering = the weakest Hann window with E >= 0)",
    )
    parser.add_argument("--source-height", type=int, metavar="N",
                        help="exact: area-downsample the probe to N rows first (default: full resolution)")
    parser.add_argument("--tolerance", type=float, default=1.0, metavar="PERCENT",
                        help="auto: largest max error in %% of the mean irradiance (default 1; the "
                             "mean error must stay below a tenth of it)")
    parser.add_argument("--to", choices=TO_CHOICES, default="latlong", help="output layout (default latlong)")
    parser.add_argument("--size", type=int, default=64, metavar="N",
                        help="lat-long height / cube face side (default 64: a 128x64 lat-long)")
    parser.add_argument("--sh-out", metavar="JSON", help="also write the SH coefficients for the shader")
    parser.add_argument("--half", action="store_true", help="write .exr as float16 (clamps above 65504)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")


def run(args) -> int:
    import numpy as np

    from relightviewer.diffuse import compute_irradiance, sh_project, write_sh_json
    from relightviewer.diffuse.sh import _check_order
    from relightviewer.errors import InputError
    from relightviewer.imageio import check_outputs
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import face_paths, probe_input_paths, read_probe, write_probe
    from relightviewer.progress import ConsoleProgress

    if not args.output and not args.sh_out:
        raise InputError("nothing to write: give -o OUT (the irradiance map) and/or --sh-out FILE.json")
    if args.size < 1:
        raise InputError(f"--size {args.size}: must be a positive number of pixels")
    _check_order(args.order)
    if args.source_height is not None and args.source_height < 1:
        raise InputError(f"--source-height {args.source_height}: must be a positive number of rows")
    if not args.tolerance > 0:
        raise InputError(f"--tolerance {args.tolerance}: must be a positive percentage")
    if args.source_height is not None and args.method != "exact":
        raise InputError("--source-height applies to --method exact only")
    outputs = []
    if args.output:
        outputs += face_paths(args.output) if args.to == "faces" else [args.output]
    if args.sh_out:
        outputs.append(args.sh_out)
    check_outputs(outputs, probe_input_paths(args.input))

    image, layout = read_probe(args.input, args.src)
    latlong = image if layout == "latlong" else convert_probe(image, layout, "latlong")
    window = None if args.window == "none" else args.window
    progress = ConsoleProgress("probe diffuse", enabled=not args.quiet)
    say = (lambda text: None) if args.quiet else print

    if args.output:
        native = "latlong" if args.to in ("latlong", "angular", "mirrorball") else "cube"
        result = compute_irradiance(
            latlong, args.method, layout=native, size=args.size, order=args.order, window=window,
            source_height=args.source_height, tolerance=args.tolerance / 100.0, progress=progress,
        )
        out = result.map
        if args.to in ("angular", "mirrorball"):
            out = convert_probe(out, "latlong", args.to, size=2 * args.size)
        elif args.to in ("cross-h", "cross-v", "strip"):
            out = convert_probe(out, "cube", args.to, size=args.size)
        options = {"half": True} if args.half and str(args.output).lower().endswith(".exr") else {}
        written = write_probe(args.output, np.maximum(out, 0.0), "faces" if args.to == "faces" else args.to, **options)
        say(f"probe diffuse: {result.describe()}")
        mean = out.reshape(-1, 3).mean(axis=0)
        say(f"probe diffuse: mean irradiance {mean[0]:.4g} {mean[1]:.4g} {mean[2]:.4g}; wrote "
            + ", ".join(str(p) for p in written))
        coeffs = result.radiance_coeffs if result.radiance_coeffs is not None and \
            result.radiance_coeffs.shape[0] == (args.order + 1) ** 2 else None
    else:
        coeffs = None
    if args.sh_out:
        if coeffs is None:
            coeffs = sh_project(latlong, args.order)
        doc = write_sh_json(args.sh_out, coeffs, window, source={
            "input": str(args.input), "layout": layout, "height": int(latlong.shape[0]), "width": int(latlong.shape[1]),
        })
        low = min(doc["min_irradiance"])
        note = "" if low >= 0 else f" (the series dips to {low:.3g}: the shader clamps; --window dering avoids it)"
        say(f"probe diffuse: wrote {doc['count']} SH coefficients, order {doc['order']}, window {doc['window']}, "
            f"to {args.sh_out}{note}")
    return 0
