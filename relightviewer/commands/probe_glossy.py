"""``relightviewer probe glossy``: prefiltered glossy levels of a light probe (GGX or Phong)."""

from __future__ import annotations

import argparse

from relightviewer.tasks.ldr_output import add_tone_arguments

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
park_glossy_r0.5.hdr, ...; with --to faces each level is six files (…_r0.25_px.hdr ...).  An
8-bit OUT (.png, .jpg, .tif) is tone-mapped with ONE exposure for every level, metered on the
probe (default Reinhard, auto; --exposure, --tonemap, --gamma), and the exposure is printed.

KTX2 (-o OUT.ktx2): one mip-mapped cube texture for engines (Filament, three.js, glTF viewers),
RGBA16F (--ktx-format rgba32f for float32; half floats clamp above 65504, which is counted):
  mip level 0            roughness 0: the probe itself, faces of --size (default 128, a power
                         of two)
  mip level k (k >= 1)   the k-th --roughness value, faces of size >> k
so the default roughness 0.25,0.5,0.75,1 gives roughness = level / (levels - 1), the mapping
glTF viewers use (lod = roughness × (mip count − 1)).  The roughness values must increase; the
levels are also listed in the file's relightviewer.roughness key.

examples:
  relightviewer probe glossy park.hdr -o park_glossy.hdr
  relightviewer probe glossy park.hdr --roughness 0.3,0.6 --lobe phong -o g.exr
  relightviewer probe glossy park.hdr --roughness 0.5 --to faces --size 32 -o g.hdr
  relightviewer probe glossy park.hdr -o park_specular.ktx2                  (5 mip levels, 128² faces)
  relightviewer probe glossy park.hdr --roughness 0.2,0.4,0.6,0.8,1 --size 256 -o spec.ktx2
"""

TO_CHOICES = ("latlong", "faces", "cross-h", "cross-v", "strip")
#: Mip level 0's face side of a .ktx2 output unless --size says.
KTX_SIZE = 128
FROM_CHOICES = ("latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "faces")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="IN", help="light probe (any layout `probe convert` reads)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="output name; _r<roughness> is added (.ktx2: one mip-mapped cube file)")
    parser.add_argument("--from", dest="src", choices=FROM_CHOICES, help="input layout (default: detected)")
    parser.add_argument("--roughness", default="0.25,0.5,0.75,1", metavar="LIST",
                        help="comma-separated roughness values in (0, 1] (default 0.25,0.5,0.75,1)")
    parser.add_argument("--lobe", choices=("ggx", "phong"), default="ggx")
    parser.add_argument("--to", choices=TO_CHOICES, help="output layout (default latlong; .ktx2 is always a cube)")
    parser.add_argument("--size", type=int, metavar="N",
                        help="lat-long height / face side for every level (.ktx2: mip level 0's face side, default "
                             f"{KTX_SIZE})")
    parser.add_argument("--ktx-format", choices=("rgba16f", "rgba32f"), default="rgba16f",
                        help=".ktx2 texel format (default rgba16f: VK_FORMAT_R16G16B16A16_SFLOAT)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    add_tone_arguments(parser)


def level_path(output, roughness: float):
    from pathlib import Path

    out = Path(output)
    return out.with_name(f"{out.stem}_r{roughness:g}{out.suffix}")


#: Options whose flag is not ``--<option>`` (for :class:`~relightviewer.errors.OptionError` messages).
FLAGS = {"layout": "--from"}


def run(args) -> int:
    from pathlib import Path

    from relightviewer.diffuse.glossy import prefilter_glossy
    from relightviewer.errors import InputError, OptionError
    from relightviewer.imageio import check_image_outputs, check_outputs
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import face_paths, probe_input_paths, read_probe, write_probe
    from relightviewer.progress import ConsoleProgress
    from relightviewer.tasks._common import check_size_budget
    from relightviewer.tasks.ldr_output import ToneMapping, is_ldr_output, tone_from_args
    from relightviewer.tasks.parsing import parse_numbers

    values = list(parse_numbers(args.roughness, "roughness", "roughness"))
    for r in values:
        if not 0.0 < r <= 1.0:  # also NaN
            raise OptionError(f"{{roughness}} {r:g}: every roughness must be in (0, 1]; roughness 0 is the probe "
                              "itself", roughness="roughness")
    if args.size is not None and args.size < 1:
        raise InputError(f"--size {args.size}: must be a positive number of pixels")
    tone = tone_from_args(args)
    if Path(args.output).suffix.lower() == ".ktx2":
        return _run_ktx2(args, values)
    to = args.to or "latlong"
    check_size_budget(args.size, "cube" if to == "faces" else to, scale=len(values))
    paths = [level_path(args.output, r) for r in values]
    outputs = [q for p in paths for q in (face_paths(p) if to == "faces" else [p])]
    check_outputs(outputs, probe_input_paths(args.input))
    check_image_outputs([args.output])
    image, layout = read_probe(args.input, args.src)
    latlong = image if layout == "latlong" else convert_probe(image, layout, "latlong")
    # an 8-bit set shares one exposure, metered on the probe: the levels stay comparable
    applied = (tone or ToneMapping()).resolve(latlong) if is_ldr_output(args.output) else None
    native = "latlong" if to == "latlong" else "cube"
    progress = ConsoleProgress("probe glossy", enabled=not args.quiet)
    levels = prefilter_glossy(latlong, values, lobe=args.lobe, layout=native, size=args.size, progress=progress)
    for level, path in zip(levels, paths):
        out = level.map
        if to in ("cross-h", "cross-v", "strip"):
            out = convert_probe(out, "cube", to, size=out.shape[1])
        note = ""
        if applied is not None:
            out, done = applied.apply(out)
            note = f"; {done.describe()}"
        written = write_probe(path, out, "faces" if to == "faces" else to)
        if not args.quiet:
            shape = "x".join(str(v) for v in level.map.shape[-2::-1]) if native == "latlong" else \
                f"6x{level.map.shape[1]}x{level.map.shape[1]}"
            print(f"probe glossy: roughness {level.roughness:g} ({args.lobe}, source "
                  f"{2 * level.source_height}x{level.source_height}) -> {shape}: " + ", ".join(map(str, written))
                  + note)
    return 0


def _run_ktx2(args, values) -> int:
    """``-o OUT.ktx2``: mip level 0 = the probe as a cube, level k = roughness ``values[k - 1]``."""
    from relightviewer.diffuse.glossy import prefilter_glossy
    from relightviewer.errors import InputError
    from relightviewer.imageio import check_outputs
    from relightviewer.imageio.ktx2 import check_cube_size, write_ktx2_cube
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import probe_input_paths, read_probe
    from relightviewer.progress import ConsoleProgress, sub_range
    from relightviewer.tasks._common import check_size_budget

    if args.to not in (None, "faces"):
        raise InputError(f"--to {args.to}: a .ktx2 output is a cube map; leave --to out (or give faces)")
    if any(b <= a for a, b in zip(values, values[1:])):
        raise InputError(f"--roughness {args.roughness}: the values must increase for a .ktx2 output (mip level k "
                         "is the k-th roughness, level 0 the probe itself)")
    size = args.size or KTX_SIZE
    try:
        check_cube_size(size, len(values) + 1, "the .ktx2 face")
    except InputError as exc:
        raise InputError(f"--size {size}: {exc}") from None
    check_size_budget(size, "cube", scale=2)  # the chain adds a third; the float32 copies as many again
    check_outputs([args.output], probe_input_paths(args.input))
    image, layout = read_probe(args.input, args.src)
    latlong = image if layout == "latlong" else convert_probe(image, layout, "latlong")
    progress = ConsoleProgress("probe glossy", enabled=not args.quiet)
    chain = [convert_probe(latlong, "latlong", "cube", size=size)]
    for k, r in enumerate(values, start=1):
        step = sub_range(progress, (k - 1) / len(values), k / len(values))
        chain.append(prefilter_glossy(latlong, [r], lobe=args.lobe, layout="cube", size=size >> k,
                                      progress=step)[0].map)  # fmt: skip
    roughness = ",".join(f"{r:g}" for r in (0.0, *values))
    clamped = write_ktx2_cube(args.output, chain, args.ktx_format,
                              metadata={"relightviewer.roughness": roughness, "relightviewer.lobe": args.lobe})
    if clamped:
        import warnings

        warnings.warn(f"{args.output}: {clamped} texel(s) brighter than 65504 (a sun) were clamped to it in the "
                      "half-float file; --ktx-format rgba32f keeps them", stacklevel=2)
    if not args.quiet:
        levels = ", ".join(f"{k}: {size >> k}² r{r}" for k, r in enumerate(roughness.split(",")))
        print(f"probe glossy: wrote {args.output} (KTX2 cube, {args.ktx_format}, {len(chain)} mip levels "
              f"[level: face, roughness] {levels}; {args.lobe})")
    return 0
