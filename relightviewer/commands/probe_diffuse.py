"""``relightviewer probe diffuse``: the irradiance (diffuse) probe of a light probe."""

from __future__ import annotations

import argparse

from relightviewer.tasks.ldr_output import add_tone_arguments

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
irradiance survives.  An 8-bit map (.png, .jpg, .tif) is a picture: tone-mapped (default
Reinhard, exposure metered on the map; --exposure, --tonemap, --gamma), never clipped, and the
exposure used is printed.

--sh-out FILE.json writes the order-N SH coefficients of the probe (whatever --method says) in
the JSON format of relightviewer.diffuse.sh: "glsl" holds 9 RGB values for the shader function
sh9Irradiance(n, c) that the file also carries.  --sh-format filament writes Filament's sh.txt
(the 9 pre-scaled lines cmgen --sh-shader/--deploy writes, in Filament's frame); --sh-format
threejs a THREE.LightProbe JSON (ObjectLoader / LightProbe.fromJSON); both take bands 0-2.

examples:
  relightviewer probe diffuse park.hdr -o park_diffuse.hdr
  relightviewer probe diffuse park.hdr --method sh --order 2 --window dering -o e.hdr --sh-out park_sh.json
  relightviewer probe diffuse park.hdr --method exact --source-height 64 --size 32 -o e.exr
  relightviewer probe diffuse park.hdr --method exact -o e_reference.hdr      (slow: full resolution)
  relightviewer probe diffuse sky_cross.exr --to faces --size 32 -o sky_e.hdr  (sky_e_px.hdr ...)
  relightviewer probe diffuse park.hdr --sh-out sh.txt --sh-format filament
  relightviewer probe diffuse park.hdr --sh-out park_probe.json --sh-format threejs
"""

TO_CHOICES = ("latlong", "faces", "cross-h", "cross-v", "strip", "angular", "mirrorball")
FROM_CHOICES = ("latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "faces")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="IN", help="light probe (any layout `probe convert` reads)")
    parser.add_argument("-o", "--output", metavar="OUT",
                        help="irradiance map (.hdr, .exr; .png/.jpg/.tif are tone-mapped pictures)")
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
    parser.add_argument("--sh-out", metavar="FILE", help="also write the SH coefficients for the shader")
    parser.add_argument("--sh-format", choices=("json", "filament", "threejs"), default="json",
                        help="--sh-out format: json (this project's, default), filament (sh.txt as cmgen writes "
                             "it: pre-scaled, E/pi), threejs (LightProbe.toJSON)")
    parser.add_argument("--half", action="store_true", help="write .exr as float16 (clamps above 65504)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    add_tone_arguments(parser)


#: Options whose flag is not ``--<option>`` (for :class:`~relightviewer.errors.OptionError` messages).
FLAGS = {"layout": "--from"}


def run(args) -> int:
    from relightviewer.errors import InputError
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks.diffuse import DiffuseOptions, run_diffuse
    from relightviewer.tasks.ldr_output import tone_from_args

    if not args.output and not args.sh_out:
        raise InputError("nothing to write: give -o OUT (the irradiance map) and/or --sh-out FILE.json")
    options = DiffuseOptions(args.input, layout=args.src, method=args.method, order=args.order, window=args.window,
                             source_height=args.source_height, tolerance=args.tolerance, to=args.to, size=args.size,
                             output=args.output, sh_out=args.sh_out, half=args.half,
                             sh_format=args.sh_format, tone=tone_from_args(args))  # fmt: skip
    result = run_diffuse(options, ConsoleProgress("probe diffuse", enabled=not args.quiet))
    say = (lambda text: None) if args.quiet else print
    if result.map is not None:
        say(f"probe diffuse: {result.irradiance.describe()}")
        mean = result.map.reshape(-1, 3).mean(axis=0)
        maps = [p for p in result.written if p != options.sh_out]
        say(f"probe diffuse: mean irradiance {mean[0]:.4g} {mean[1]:.4g} {mean[2]:.4g}; wrote "
            + ", ".join(str(p) for p in maps))
        if result.tone is not None:
            say(f"probe diffuse: {result.tone.describe()}")
    if result.sh is not None:
        doc = result.sh
        low = min(doc["min_irradiance"])
        note = "" if low >= 0 else f" (the series dips to {low:.3g}: the shader clamps; --window dering avoids it)"
        say(f"probe diffuse: wrote {doc['count']} SH coefficients, order {doc['order']}, window {doc['window']}, "
            f"to {args.sh_out}{note}")
    return 0
