"""The irradiance (diffuse) probe of a light probe (``probe diffuse`` on the command line,
*Compute diffuse probe* in the GUI)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.errors import OptionError
from relightviewer.progress import ProgressFn
from relightviewer.tasks._common import (
    as_path,
    check_choice,
    check_int,
    check_number,
    check_output_folder,
    check_size_budget,
    set_field,
)
from relightviewer.tasks.convert import INPUT_LAYOUTS
from relightviewer.tasks.ldr_output import AppliedTone, ToneMapping, tonemap_output

__all__ = ["METHODS", "WINDOWS", "OUTPUT_LAYOUTS", "DiffuseOptions", "DiffuseTaskResult", "run_diffuse"]

METHODS = ("auto", "sh", "exact")
#: SH deringing windows (``None``: none).
WINDOWS = ("hann", "lanczos", "dering")
OUTPUT_LAYOUTS = ("latlong", "faces", "cross-h", "cross-v", "strip", "angular", "mirrorball")
#: Highest SH order (as :func:`relightviewer.diffuse.sh.sh_project` allows for irradiance).
MAX_ORDER = 16


@dataclass(frozen=True)
class DiffuseOptions:
    """Options of :func:`run_diffuse`.

    Attributes
    ----------
    input : Path
        A light probe (any layout ``probe convert`` reads).
    layout : str, optional
        Its layout; detected when None.
    method : {"auto", "sh", "exact"}
    order : int
        SH order (bands 0..order).
    window : {None, "hann", "lanczos", "dering"}
        SH deringing window (``"none"`` is taken as None).
    source_height : int, optional
        ``exact``: area-downsample the probe to this many rows first.
    tolerance : float
        ``auto``: largest max error in percent of the mean irradiance.
    to : str
        Output layout, one of :data:`OUTPUT_LAYOUTS`.
    size : int
        Lat-long height / cube face side of the irradiance map (disks: 2 size).
    output : Path, optional
        The irradiance map to write.
    sh_out : Path, optional
        The SH coefficients to write (JSON for the shader).  With ``sh_out`` alone the map is
        not computed.
    sh_format : {"json", "filament", "threejs"}
        ``sh_out``'s format: this project's JSON, Filament's ``sh.txt`` as cmgen writes it, or a
        three.js ``LightProbe`` JSON (:mod:`relightviewer.diffuse.sh_formats`).
    half : bool
        Write .exr as float16.
    tone : ToneMapping, optional
        How an 8-bit map (.png, .jpg, .tif) is tone-mapped (default: Reinhard, exposure metered
        on the irradiance map); HDR maps are written as they are.
    """

    input: Path
    layout: str | None = None
    method: str = "auto"
    order: int = 2
    window: str | None = None
    source_height: int | None = None
    tolerance: float = 1.0
    to: str = "latlong"
    size: int = 64
    output: Path | None = None
    sh_out: Path | None = None
    half: bool = False
    sh_format: str = "json"
    tone: ToneMapping | None = None

    def __post_init__(self):
        for name in ("input", "output", "sh_out"):
            set_field(self, name, as_path(getattr(self, name)))
        if self.layout is not None:
            check_choice(self.layout, INPUT_LAYOUTS, "layout", "input layout")
        check_choice(self.method, METHODS, "method", "method")
        check_int(self.order, "order", "SH order", minimum=0, maximum=MAX_ORDER,
                  problem=f"must be an integer in 0..{MAX_ORDER} (bands above 2 carry < 1 % of the irradiance)")
        if self.window == "none":
            set_field(self, "window", None)
        if self.window is not None:
            check_choice(self.window, WINDOWS, "window", "SH window")
        check_int(self.source_height, "source_height", "source height", minimum=1, optional=True,
                  problem="must be a positive number of rows")
        check_number(self.tolerance, "tolerance", "tolerance", minimum=0.0, strict=True,
                     problem="must be a positive percentage")
        check_choice(self.to, OUTPUT_LAYOUTS, "to", "output layout")
        check_int(self.size, "size", "size", minimum=1, problem="must be a positive number of pixels")
        check_choice(self.sh_format, ("json", "filament", "threejs"), "sh_format", "SH file format")
        disk = self.to in ("angular", "mirrorball")  # disks are 2 size square
        check_size_budget(2 * self.size if disk else self.size, "cube" if self.to == "faces" else self.to)
        if self.source_height is not None and self.method != "exact":
            raise OptionError("{source_height} applies to {method} exact only", source_height="a source height",
                              method="method")

    @property
    def computes_map(self) -> bool:
        """Whether the irradiance map is computed (not for an SH file alone)."""
        return self.output is not None or self.sh_out is None


@dataclass
class DiffuseTaskResult:
    """What :func:`run_diffuse` produced.

    probe : the input probe in its own layout (float32; the irradiance is computed from its
        pixels, whatever the layout)
    layout : the input's layout (as given or detected)
    latlong : (H, 2H, 3) float32, the input probe as a lat-long (converted on first use)
    irradiance : :class:`relightviewer.diffuse.IrradianceResult` or None (SH file alone)
    map : the irradiance map in layout ``to``, clamped at 0, or None
    sh : the SH document written to ``sh_out``, or None
    written : the files written
    tone : the tone mapping of an 8-bit map (its exposure), or None
    """

    probe: np.ndarray
    layout: str
    irradiance: object | None = None
    map: np.ndarray | None = None
    sh: dict | None = None
    written: list[Path] = field(default_factory=list)
    tone: AppliedTone | None = None
    _latlong: np.ndarray | None = field(default=None, repr=False)

    @property
    def latlong(self) -> np.ndarray:
        """The input probe as a lat-long (the probe itself when it is one; converted once)."""
        if self._latlong is None:
            if self.layout == "latlong":
                self._latlong = np.asarray(self.probe, dtype=np.float32)
            else:
                from relightviewer.probe.convert import convert_probe

                self._latlong = convert_probe(self.probe, self.layout, "latlong")
        return self._latlong


def run_diffuse(options: DiffuseOptions, progress: ProgressFn | None = None) -> DiffuseTaskResult:
    """Compute the irradiance map (and/or the SH coefficients) of the probe; write them when asked."""
    from relightviewer.diffuse import compute_irradiance, probe_sh_project
    from relightviewer.diffuse.sh_formats import write_sh
    from relightviewer.imageio import check_image_outputs, check_outputs
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import face_paths, probe_input_paths, read_probe, write_probe

    outputs = []
    if options.output is not None:
        outputs += face_paths(options.output) if options.to == "faces" else [options.output]
    if options.sh_out is not None:
        outputs.append(options.sh_out)
    check_outputs(outputs, probe_input_paths(options.input))
    check_image_outputs([options.output])  # an unknown suffix costs no work
    check_output_folder(options.output)
    check_output_folder(options.sh_out)
    # The probe stays in its own layout: SH and exact sums read its pixels with their solid
    # angles (relightviewer.diffuse.sources), no full-resolution lat-long is made.
    image, layout = read_probe(options.input, options.layout)
    if layout == "latlong":
        image = np.asarray(image, dtype=np.float32)
    result = DiffuseTaskResult(image, layout)
    coeffs = None
    if options.computes_map:
        native = "latlong" if options.to in ("latlong", "angular", "mirrorball") else "cube"
        irradiance = compute_irradiance(
            image, options.method, source_layout=layout, layout=native, size=options.size, order=options.order,
            window=options.window,
            source_height=options.source_height, tolerance=options.tolerance / 100.0, progress=progress,
        )  # fmt: skip
        out = irradiance.map
        if options.to in ("angular", "mirrorball"):
            out = convert_probe(out, "latlong", options.to, size=2 * options.size)
        elif options.to in ("cross-h", "cross-v", "strip"):
            out = convert_probe(out, "cube", options.to, size=options.size)
        result.irradiance, result.map = irradiance, np.maximum(out, 0.0)
        if options.output is not None:
            half = options.half and options.output.suffix.lower() == ".exr"
            data, result.tone = tonemap_output(options.output, result.map, options.tone)
            result.written += write_probe(options.output, data, "faces" if options.to == "faces" else options.to,
                                          **({"half": True} if half else {}))  # fmt: skip
        own = irradiance.radiance_coeffs
        if own is not None and own.shape[0] == (options.order + 1) ** 2:
            coeffs = own
    if options.sh_out is not None:
        if coeffs is None:
            coeffs = probe_sh_project(image, layout, options.order)
        result.sh = write_sh(options.sh_out, coeffs, options.sh_format, options.window, source={
            "input": str(options.input), "layout": layout, "height": int(image.shape[-3]),
            "width": int(image.shape[-2]),
        })  # fmt: skip
        result.written.append(options.sh_out)
    return result
