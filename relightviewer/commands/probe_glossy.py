"""``relightviewer probe glossy``: prefiltered glossy levels of a light probe (GGX or Phong)."""

from __future__ import annotations

import argparse

HELP = "prefiltered glossy levels of a light probe for rough reflections (GGX or Phong lobes)"
DESCRIPTION = """\
Prefilter a light probe for glossy materials: one map per roughness, the probe convolved with
the material's lobe around the reflected direction (split-sum, n = v = r).  GGX (default) uses
alpha = roughness²; --lobe phong uses the equivalent exponent 2/alpha² − 2.  The sum is exact
over an area-downsampled source sized to the lobe (a sun keeps its direction); each level is
written at a size that follows the lobe (128x64 for roughness 0.25 down to 16x8), unless
--size is given.  Needed only when a scene has materials between diffuse and mirror;
roughness 0 is the probe itself.

Files: OUT's stem gets _r<roughness> per level: -o park_glossy.hdr writes park_glossy_r0.25.hdr,
park_glossy_r0.5.hdr, ...; with --to faces each level is six files (…_r0.25_px.hdr ...).

examples:
  relightviewer probe glossy park.hdr -o park_glossy.hdr
  relightviewer probe glossy park.hdr --roughness 0.3,0.6 --lobe phong -o g.exr
  relightviewer probe glossy park.hdr --roughness 0.5 --to faces --size 32 -o g.hdr
"""

TO_CHOICES = ("latlong", "faces", "cross-h", "cross-v", "strip")
FROM_CHOICES = ("latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "faces")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="IN", help="light probe (any layout `probe convert` reads)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="output name; _r<roughness> is added")
    parser.add_argument("--from", dest="src", choices=FROM_CHOICES, help="input layout (default: detected)")
    parser.add_argument("--roughness", default="0.25,0.5,0.75,1", metavar="LIST",
                        help="comma-separated roughness values in (0, 1] (default 0.25,0.5,0.75,1)")
    parser.add_argument("--lobe", choices=("ggx", "phong"), default="ggx")
    parser.add_argument("--to", choices=TO_CHOICES, default="latlong", help="output layout (default latlong)")
    parser.add_argument("--size", type=int, metavar="N", help="lat-long height / face side for every level")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")


def level_path(output, roughness: float):
    from pathlib import Path

    out = Path(output)
    return out.with_name(f"{out.stem}_r{roughness:g}{out.suffix}")


#: Options whose flag is not ``--<option>`` (for :class:`~relightviewer.errors.OptionError` messages).
FLAGS = {"layout": "--from"}


def run(args) -> int:
    from relightviewer.diffuse.glossy import prefilter_glossy
    from relightviewer.errors import InputError, OptionError
    from relightviewer.imageio import check_image_outputs, check_outputs
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import face_paths, probe_input_paths, read_probe, write_probe
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks._common import check_size_budget
    from relightviewer.tasks.parsing import parse_numbers

    values = list(parse_numbers(args.roughness, "roughness", "roughness"))
    for r in values:
        if not 0.0 < r <= 1.0:  # also NaN
            raise OptionError(f"{{roughness}} {r:g}: every roughness must be in (0, 1]; roughness 0 is the probe "
                              "itself", roughness="roughness")
    if args.size is not None and args.size < 1:
        raise InputError(f"--size {args.size}: must be a positive number of pixels")
    check_size_budget(args.size, "cube" if args.to == "faces" else args.to, scale=len(values))
    paths = [level_path(args.output, r) for r in values]
    outputs = [q for p in paths for q in (face_paths(p) if args.to == "faces" else [p])]
    check_outputs(outputs, probe_input_paths(args.input))
    check_image_outputs([args.output])
    image, layout = read_probe(args.input, args.src)
    latlong = image if layout == "latlong" else convert_probe(image, layout, "latlong")
    native = "latlong" if args.to == "latlong" else "cube"
    progress = ConsoleProgress("probe glossy", enabled=not args.quiet)
    levels = prefilter_glossy(latlong, values, lobe=args.lobe, layout=native, size=args.size, progress=progress)
    for level, path in zip(levels, paths):
        out = level.map
        if args.to in ("cross-h", "cross-v", "strip"):
            out = convert_probe(out, "cube", args.to, size=out.shape[1])
        written = write_probe(path, out, "faces" if args.to == "faces" else args.to)
        if not args.quiet:
            shape = "x".join(str(v) for v in level.map.shape[-2::-1]) if native == "latlong" else \
                f"6x{level.map.shape[1]}x{level.map.shape[1]}"
            print(f"probe glossy: roughness {level.roughness:g} ({args.lobe}, source "
                  f"{2 * level.source_height}x{level.source_height}) -> {shape}: " + ", ".join(map(str, written)))
    return 0
