"""Two back-to-back fisheyes (or a dual-fisheye frame, or each lens's exposures) → one lat-long
probe (``probe stitch`` on the command line, *Stitch fisheye* in the GUI)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError, OptionError
from relightviewer.progress import ProgressFn, sub_range
from relightviewer.tasks._common import (
    as_path,
    as_paths,
    check_choice,
    check_int,
    check_number,
    check_size_budget,
    check_tuple,
    set_field,
)
from relightviewer.tasks.ldr_output import AppliedTone, ToneMapping, tonemap_output
from relightviewer.tasks.merge import METHODS

__all__ = ["LENSES", "StitchOptions", "StitchTaskResult", "run_stitch"]

#: Lens models.
LENSES = ("equidistant", "equisolid")


@dataclass(frozen=True)
class StitchOptions:
    """Options of :func:`run_stitch`.

    Attributes
    ----------
    front, back : tuple of Path
        Each lens's photo, or the same number P >= 2 of exposures of each (merged per lens).
    dual : tuple of Path
        Instead: dual-fisheye frame(s), FRONT circle left, BACK circle right (P >= 2: exposures).
    output : Path, optional
        The lat-long probe to write (.hdr, .exr, .png ...); None: only return it.
    fov : float
        Degrees the detected rim of each lens spans.
    lens : {"equidistant", "equisolid"}
    size : int, optional
        Output height (width 2 size); default: the fisheyes' own resolution.
    times : Path, tuple of float or None
        Exposure times of each lens's exposures: a list file, seconds, or None (EXIF).
    method : str
        HDR merge method for exposures.
    circles : ((cx, cy, r), (cx, cy, r)), optional
        Front and back image circles in pixels (for ``dual``: frame coordinates); detected when None.
    blend : float, optional
        Blend band width in degrees (default: 80 % of the overlap).
    rim_margin : float
        Degrees inside each rim left out of the blend.
    refine, refine_fov, equalise : bool
        Refine the back lens's rotation (and the common field of view); equalise the lenses' colour.
    srgb : bool
        Decode sRGB-encoded single exposures to linear first.
    clip : float, optional
        Single, unmerged exposures: values at or above this (in the encoded values) are taken as
        clipped when the lenses are compared (0.98 for display values; None for an HDR frame).
    back_rotation : (yaw, pitch, roll), optional
        Start rotation of the back lens in degrees.
    tone : ToneMapping, optional
        How an 8-bit output is tone-mapped; default Reinhard with auto exposure for linear
        (merged, HDR or --srgb) data, none (the values as they are) for single LDR photos,
        which hold display values already.
    """

    front: tuple[Path, ...] = ()
    back: tuple[Path, ...] = ()
    dual: tuple[Path, ...] = ()
    output: Path | None = None
    fov: float = 194.0
    lens: str = "equidistant"
    size: int | None = None
    times: Path | tuple[float, ...] | None = None
    method: str = "debevec1997"
    circles: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    blend: float | None = None
    rim_margin: float = 2.0
    refine: bool = True
    refine_fov: bool = False
    equalise: bool = True
    srgb: bool = False
    clip: float | None = 0.98
    back_rotation: tuple[float, float, float] | None = None
    tone: ToneMapping | None = None

    def __post_init__(self):
        for name in ("front", "back", "dual"):
            set_field(self, name, as_paths(getattr(self, name)))
        set_field(self, "output", as_path(self.output))
        if self.dual and (self.front or self.back):
            raise InputError("give either front and back fisheye photos or dual-fisheye frames, not both")
        if not self.dual and (not self.front or len(self.front) != len(self.back)):
            raise InputError(f"give front and back fisheye photos, the same number of exposures each "
                             f"(got {len(self.front)} and {len(self.back)}), or dual-fisheye frames")  # fmt: skip
        check_number(self.fov, "fov", "field of view", minimum=0.0, strict=True, maximum=360.0,
                     problem="must be degrees in (0, 360]")
        check_choice(self.lens, LENSES, "lens", "lens model")
        check_int(self.size, "size", "size", minimum=2, optional=True, problem="must be at least 2")
        check_size_budget(self.size, "latlong")
        check_choice(self.method, METHODS, "method", "merge method")
        per_lens = len(self.dual) or len(self.front)
        if isinstance(self.times, str | Path):
            set_field(self, "times", Path(self.times))
            if not self.times.is_file():
                raise InputError(f"{self.times}: no such exposure list file")
        if self.times is not None and per_lens < 2:
            raise OptionError("{times}: at least two exposures per lens are needed", times="exposure times")
        if isinstance(self.times, tuple | list):
            times = tuple(self.times)
            if len(times) != per_lens:
                raise OptionError(f"{{times}}: {len(times)} exposure times for {per_lens} exposures per lens",
                                  times="exposure times")
            times = check_tuple(times, per_lens, "times", "exposure times", what="seconds")
            if min(times) <= 0:
                raise OptionError("{times}: exposure times must be positive seconds", times="exposure times")
            set_field(self, "times", times)
        if self.circles is not None:
            circles = tuple(self.circles)
            if len(circles) != 2:
                raise OptionError(f"{{circle}}: give two circles, front then back, got {len(circles)}",
                                  circle="circles")
            circles = tuple(check_tuple(c, 3, "circle", "circle", what="numbers CX,CY,R") for c in circles)
            if min(c[2] for c in circles) <= 0:
                raise OptionError("{circle}: the radius must be positive", circle="circle")
            set_field(self, "circles", circles)
        check_number(self.blend, "blend", "blend band", minimum=0.0, optional=True, problem="must be ≥ 0 degrees")
        check_number(self.rim_margin, "rim_margin", "rim margin", minimum=0.0, problem="must be ≥ 0 degrees")
        if self.rim_margin >= self.fov / 2:
            raise OptionError(f"{{rim_margin}} {self.rim_margin:g}: must be smaller than half the field of view "
                              f"({self.fov / 2:g}°), or nothing of the lens is left", rim_margin="rim margin")
        check_number(self.blend, "blend", "blend band", maximum=self.fov, optional=True,
                     problem=f"must be at most the field of view ({self.fov:g}°)")
        check_number(self.clip, "clip", "clip level", minimum=0.0, strict=True, optional=True,
                     problem="must be positive")
        set_field(self, "back_rotation", check_tuple(self.back_rotation, 3, "rotation", "back lens rotation",
                                                     what="angles YAW,PITCH,ROLL"))

    def inputs(self) -> list[Path]:
        """Every file the task reads (for :func:`~relightviewer.imageio.check_outputs`)."""
        return [*self.dual, *self.front, *self.back, *([self.times] if isinstance(self.times, Path) else [])]


@dataclass
class StitchTaskResult:
    """What :func:`run_stitch` produced.

    image : (size, 2 size, 3) float32 lat-long probe
    report : :class:`relightviewer.probe.fisheye.StitchReport` (circles, seam residuals ...)
    merged : summary of the per-lens HDR merge, empty for single exposures
    circle_fits : how each circle of a dual frame was found, empty otherwise
    written : the files written
    tone : the tone mapping of an 8-bit output (its exposure), or None
    """

    image: np.ndarray
    report: object
    merged: str = ""
    circle_fits: str = ""
    written: list[Path] = field(default_factory=list)
    tone: AppliedTone | None = None


def _times(options: StitchOptions, paths):
    if isinstance(options.times, Path):
        from relightviewer.hdr.times import times_for_files

        return times_for_files(paths, options.times)
    return None if options.times is None else list(options.times)


def _check_circle(cx: float, cy: float, r: float, shape, side: str) -> None:
    """A given image circle must have its centre in the lens's image and fit its diagonal (a
    full-frame fisheye's circle may extend past the frame, but not anywhere)."""
    h, w = shape[:2]
    if not (-0.5 <= cx <= w - 0.5 and -0.5 <= cy <= h - 0.5) or r > float(np.hypot(w, h)):
        raise OptionError(f"{{circle}} {cx:g},{cy:g},{r:g}: the {side} circle must have its centre inside the "
                          f"{w}x{h} lens image and a radius of at most its diagonal", circle="image circle")


def run_stitch(options: StitchOptions, progress: ProgressFn | None = None) -> StitchTaskResult:
    """Stitch the fisheyes into a lat-long probe; write it when ``options.output`` is set.

    Exposures are merged per lens first (progress 0–0.5), because merging needs the camera's
    unresampled codes; then the circles are detected (unless given), the back lens's rotation
    refined and the halves blended (:func:`relightviewer.probe.fisheye.stitch_fisheyes`).
    """
    from relightviewer.imageio import check_image_outputs, check_outputs, read_image, sniff_format, write_image
    from relightviewer.probe.fisheye import BACK_BASE, FisheyeLens, split_dual, stitch_fisheyes
    from relightviewer.probe.fisheye_hdr import merge_dual_exposures, merge_fisheye_exposures

    check_outputs([options.output], options.inputs())
    check_image_outputs([options.output])
    circles = list(options.circles) if options.circles is not None else []
    merged = fits_note = ""
    clip = None
    sources = ("given", "given") if circles else ("detected", "detected")
    multi = len(options.dual or options.front) > 1
    stitch_progress = sub_range(progress, 0.5, 1.0) if multi else progress
    if options.dual:
        frames = options.dual
        if multi:
            res = merge_dual_exposures(frames, _times(options, frames), method=options.method,
                                       progress=sub_range(progress, 0.0, 0.5))  # fmt: skip
            frame, merged = res.radiance, res.summary()
        else:
            frame, clip = read_image(frames[0]), options.clip
        front_img, back_img, off = split_dual(frame)
        if circles:
            circles[1] = (circles[1][0] - off, circles[1][1], circles[1][2])
        else:
            from relightviewer.probe.fisheye import detect_dual_circles

            (c1, c2), sources, fits = detect_dual_circles(frame, name=str(frames[0]), with_fits=True)
            if sources == ("nominal", "nominal"):  # not a dual-fisheye frame (or rims it cannot see)
                raise OptionError(
                    f"{frames[0]}: no fisheye image circle found in either half (no rim falling into a dark "
                    "outside); is this a dual-fisheye frame? Give {circle} CX,CY,R twice (front, then back)",
                    circle="the image circles")
            circles = [c1, (c2[0] - off, c2[1], c2[2])]
            fits_note = "; ".join(
                f"{side} {'no rim found' if fit is None else fit.describe()} -> {src}"
                for side, fit, src in zip(("front (left half)", "back (right half)"), fits, sources)
            )
    elif multi:
        front_img, back_img, res = merge_fisheye_exposures(
            options.front, options.back, _times(options, options.front), method=options.method,
            progress=sub_range(progress, 0.0, 0.5),
        )
        merged = res.summary()
    else:
        front_img, back_img = read_image(options.front[0]), read_image(options.back[0])
        clip = options.clip
    if options.srgb and not merged:
        from relightviewer.intrinsic.linearize import srgb_to_linear

        front_img, back_img = srgb_to_linear(front_img), srgb_to_linear(back_img)
        clip = None if clip is None else float(srgb_to_linear(np.float32(clip)))
    front = back = None
    back_rot = BACK_BASE
    if options.back_rotation is not None:
        from relightviewer.probe.rotation import rotation_matrix

        back_rot = BACK_BASE @ rotation_matrix(*options.back_rotation)
    if options.circles is not None:
        for (cx, cy, r), img, side in zip(circles, (front_img, back_img), ("front", "back")):
            _check_circle(cx, cy, r, img.shape, side)
    if circles:
        front = FisheyeLens(*circles[0], fov=options.fov, model=options.lens)
        back = FisheyeLens(*circles[1], fov=options.fov, model=options.lens, rotation=back_rot)
    elif options.back_rotation is not None:
        from relightviewer.probe.fisheye import detect_circle

        back = FisheyeLens(*detect_circle(back_img, name="back image"), fov=options.fov, model=options.lens,
                           rotation=back_rot)  # fmt: skip
    out, rep = stitch_fisheyes(
        front_img, back_img, front, back, options.size, fov=options.fov, model=options.lens, band=options.blend,
        refine=options.refine, refine_fov=options.refine_fov, equalise=options.equalise, clip=clip,
        rim_margin=options.rim_margin, progress=stitch_progress,
    )  # fmt: skip
    if options.dual or not options.circles:
        rep.circle_sources = tuple(sources)
    written, applied = [], None
    if options.output is not None:
        tone = options.tone
        first = (options.dual or options.front)[0]
        if tone is None and not merged and not options.srgb and sniff_format(first) == "ldr":
            tone = ToneMapping(op="none")  # one LDR photo per lens: display values already, written as they are
        data, applied = tonemap_output(options.output, out, tone)
        write_image(options.output, data)
        written.append(options.output)
    return StitchTaskResult(out, rep, merged, fits_note, written, applied)
