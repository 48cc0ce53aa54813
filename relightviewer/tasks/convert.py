"""Change a light probe's layout, size and orientation (``probe convert`` on the command line,
*Convert probe* in the GUI)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.progress import ProgressFn
from relightviewer.tasks._common import as_path, check_choice, check_int, check_size_budget, check_tuple, set_field
from relightviewer.tasks.ldr_output import AppliedTone, ToneMapping, tonemap_output

__all__ = ["LAYOUTS", "INPUT_LAYOUTS", "ConvertOptions", "ConvertTaskResult", "read_latlong", "run_convert"]

#: Probe layouts of files (``faces``: six files NAME_px ... NAME_nz).
LAYOUTS = ("latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "faces")
#: Layouts an input may be declared as (``cube``: a ``(6, N, N, 3)`` face stack, as ``faces``).
INPUT_LAYOUTS = (*LAYOUTS, "cube")


@dataclass(frozen=True)
class ConvertOptions:
    """Options of :func:`run_convert`.

    Attributes
    ----------
    input : Path
        A probe file, a six-face folder, or a face pattern with ``{face}``.
    to : str
        Output layout, one of :data:`LAYOUTS`.
    layout : str, optional
        The input's layout (:data:`INPUT_LAYOUTS`); detected (envmap attribute, aspect ratio,
        name) when None.
    size : int, optional
        Output size: lat-long height, cube face side or disk side (default: about the input's).
    rotation : (yaw, pitch, roll), optional
        Degrees: yaw about +Y, pitch about +X, roll about +Z.
    output : Path, optional
        The file to write (``faces``: NAME.ext → NAME_px.ext ...); None: only return the probe.
    half : bool
        Write .exr as float16.
    tone : ToneMapping, optional
        How an 8-bit output (.png, .jpg, .tif) is tone-mapped (default :class:`ToneMapping`:
        Reinhard, auto exposure); HDR outputs are written as they are.
    """

    input: Path
    to: str = "latlong"
    layout: str | None = None
    size: int | None = None
    rotation: tuple[float, float, float] | None = None
    output: Path | None = None
    half: bool = False
    tone: ToneMapping | None = None

    def __post_init__(self):
        set_field(self, "input", as_path(self.input))
        set_field(self, "output", as_path(self.output))
        check_choice(self.to, LAYOUTS, "to", "output layout")
        if self.layout is not None:
            check_choice(self.layout, INPUT_LAYOUTS, "layout", "input layout")
        check_int(self.size, "size", "size", minimum=1, optional=True, problem="must be a positive number of pixels")
        check_size_budget(self.size, self.to)
        set_field(self, "rotation", check_tuple(self.rotation, 3, "rotation", "rotation",
                                                what="angles YAW,PITCH,ROLL"))


@dataclass
class ConvertTaskResult:
    """What :func:`run_convert` produced: ``image`` in layout ``to`` (float32; ``(6, N, N, 3)``
    for faces), the input's ``layout`` (as given or detected), the files ``written`` and, for an
    8-bit output, the ``tone`` mapping it was written with (its exposure).  ``image`` is None
    when the output was streamed to its file (``run_convert(stream=True)``); ``shape`` is the
    output's shape either way."""

    image: np.ndarray | None
    layout: str
    to: str
    written: list[Path] = field(default_factory=list)
    tone: AppliedTone | None = None
    shape: tuple[int, ...] = ()

    def __post_init__(self):
        if not self.shape and self.image is not None:
            self.shape = tuple(self.image.shape)


def read_latlong(path, layout: str | None = None, progress: ProgressFn | None = None) -> tuple[np.ndarray, str]:
    """A probe file as a lat-long ``(H, 2H, 3)`` float32 array and the layout it was in."""
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import read_probe

    image, found = read_probe(path, layout)
    if found == "latlong":
        return np.asarray(image, dtype=np.float32), found
    return convert_probe(image, found, "latlong", progress=progress), found


def run_convert(options: ConvertOptions, progress: ProgressFn | None = None, *, stream: bool = False
                ) -> ConvertTaskResult:
    """Read the probe, convert it (area-correct resampling, rotation) and write it when asked.

    ``stream``: an output whose writer takes row bands (:func:`relightviewer.probe.io.writes_in_bands`)
    is computed and written band by band and not kept (the result's ``image`` is None, ``shape``
    says what was written)."""
    from relightviewer.imageio import check_image_outputs, check_outputs
    from relightviewer.probe.convert import convert_probe, convert_probe_bands
    from relightviewer.probe.imf_envmap import ENVMAP_OF, convert_envmap, convert_envmap_bands, direct_envmap_size
    from relightviewer.probe.io import (
        face_paths,
        from_envmap_grid,
        probe_input_paths,
        read_probe,
        stream_probe,
        write_probe,
        writes_in_bands,
    )

    written, tone = [], None
    if options.output is not None:  # every output checked before the input is read
        outputs = face_paths(options.output) if options.to == "faces" else [options.output]
        check_outputs(outputs, probe_input_paths(options.input))
        check_image_outputs([options.output])
    image, src, envmap = read_probe(options.input, options.layout, envmap_grid=True)
    n = direct_envmap_size(np.shape(image), envmap, options.to, options.size, options.rotation, options.output)
    if n is not None:  # an OpenEXR envmap written as one: converted on OpenEXR's grids
        dst = ENVMAP_OF[options.to]
        if stream:  # band by band (an unchanged image: its own rows), a 16k probe in 2 GB (#17)
            from relightviewer.imageio.exr import write_exr_bands

            shape = (n, 2 * n, 3) if dst == "latlong" else (6 * n, n, 3)
            write_exr_bands(options.output, shape[0], shape[1], convert_envmap_bands(image, envmap, dst, n),
                            half=bool(options.half), envmap=dst)  # fmt: skip
            return ConvertTaskResult(None, src, options.to, [Path(options.output)], shape=shape)
        direct = convert_envmap(image, envmap, dst, n)
        written = write_probe(options.output, direct, options.to, envmap=dst,
                              **({"half": True} if options.half else {}))  # fmt: skip
        return ConvertTaskResult(from_envmap_grid(direct.copy(), options.to, dst), src, options.to, list(written))
    image = from_envmap_grid(image, src, envmap)
    if stream and options.output is not None and writes_in_bands(options.output, options.to):
        # written band by band (8-bit: tone-mapped as the whole image would be), the input
        # overwritten as it is used: a 16k probe in 2 GB (#17)
        conv = convert_probe_bands(image, src, options.to, size=options.size, rotation=options.rotation,
                                   progress=progress, overwrite_input=True)  # fmt: skip
        del image
        half = options.half and options.output.suffix.lower() == ".exr"
        written, tone = stream_probe(options.output, conv, options.to, half=half, tone=options.tone)
        return ConvertTaskResult(None, src, options.to, list(written), tone, shape=conv.file_shape())
    out = convert_probe(image, src, options.to, size=options.size, rotation=options.rotation, progress=progress)
    if options.output is not None:
        half = options.half and options.output.suffix.lower() == ".exr"
        data, tone = tonemap_output(options.output, out, options.tone)  # all faces share one exposure
        written = write_probe(options.output, data, options.to, openexr_envmap=True,
                              **({"half": True} if half else {}))  # fmt: skip
    return ConvertTaskResult(out, src, options.to, list(written), tone)
