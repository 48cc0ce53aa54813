"""HDR from a bracket: recover the camera response (``hdr response``) and merge the exposures
into a radiance map (``hdr merge`` on the command line, *Merge exposures* in the GUI)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError, OptionError
from relightviewer.progress import ProgressFn, report, sub_range
from relightviewer.tasks._common import (
    as_path,
    as_paths,
    check_choice,
    check_int,
    check_number,
    check_output_folder,
    check_tuple,
    set_field,
)

__all__ = ["METHODS", "WEIGHTS", "ALIGNMENTS", "BracketOptions", "ResponseOptions", "MergeOptions",
           "ResponseTaskResult",
           "MergeTaskResult", "read_bracket", "run_response", "run_merge"]

#: Response recovery and merge methods.
METHODS = ("debevec1997", "robertson2003")
#: Merge weightings (``None``: the method's default).
WEIGHTS = ("noise", "hat", "gaussian", "uniform")
#: Alignment of hand-held brackets: none, Ward's MTB translation, or an ECC homography per exposure.
ALIGNMENTS = ("none", "translation", "homography")


@dataclass(frozen=True)
class BracketOptions:
    """The bracket and how the response is fitted to it (shared by response and merge).

    Attributes
    ----------
    images : tuple of Path
        The bracketed LDR exposures (8- or 16-bit), at least two.
    times : Path, tuple of float or None
        An exposure list file (``name seconds`` lines), the exposure time of each image in
        seconds, or None to read them from EXIF (time × aperture × ISO, see
        :func:`~relightviewer.hdr.times.exif_exposures`).
    ev_step : float, optional
        Stops between neighbouring exposures, for a bracket without EXIF: the images are ordered
        by brightness (:func:`~relightviewer.hdr.times.ev_step_exposures`); not with ``times``.
    raw_wb : {"as-shot", "daylight", "none"}
        White balance of a RAW/DNG bracket (read through rawpy, linear: no response recovery).
    method : {"debevec1997", "robertson2003"}
    mask : Path, optional
        An image of the same size: white (channel mean > 0.5) = use, black = never sampled — the
        meaning ``reflectance --mask`` has.
    invert_mask : bool
        The mask marks the pixels to leave out instead (white = never sampled).
    exclude_color : (3,) int, optional
        Codes never sampled (e.g. ``(0, 0, 255)`` borders).
    grey_patch : (4,) int, optional
        ``(x0, y0, x1, y1)``: a pixel box of a grey object for the colour balance.
    samples : int
        Pixels sampled for the response fit (>= 10).
    smoothness : float, optional
        Debevec's smoothness lambda (>= 0; default :data:`~relightviewer.hdr.debevec1997.DEFAULT_SMOOTHNESS`).
    bins : int
        Code bins for 16-bit input (a power of two, checked by the fit).
    align : {"none", "translation", "homography"} or bool
        Align hand-held exposures first: ``"translation"`` (or True) by Ward's median threshold
        bitmaps, ``"homography"`` by ECC through OpenCV (rotation, scale, perspective:
        :mod:`relightviewer.hdr.align_ecc`), each cropped to the common area.
    """

    images: tuple[Path, ...]
    times: Path | tuple[float, ...] | None = None
    method: str = "debevec1997"
    mask: Path | None = None
    invert_mask: bool = False
    exclude_color: tuple[int, int, int] | None = None
    grey_patch: tuple[int, int, int, int] | None = None
    samples: int = 4096
    smoothness: float | None = None
    bins: int = 256
    align: bool | str = "none"
    ev_step: float | None = None
    raw_wb: str = "as-shot"

    def __post_init__(self):
        set_field(self, "images", as_paths(self.images))
        if len(self.images) < 2:
            where = f"{self.images[0]}: " if self.images else ""
            got = ("none", "one")[len(self.images)]
            raise InputError(f"{where}an HDR merge needs at least two exposures, got {got}")
        if isinstance(self.times, str | Path):
            set_field(self, "times", Path(self.times))
            if not self.times.is_file():
                raise InputError(f"{self.times}: no such exposure list file")
        elif self.times is not None:
            from relightviewer.hdr.times import time_problem

            times = check_tuple(self.times, len(self.images), "times", "exposure times", what="seconds")
            if min(times) <= 0:
                raise OptionError("{times}: exposure times must be positive seconds", times="exposure times")
            bad = [t for t in times if time_problem(t)]
            if bad:
                raise OptionError(f"{{times}} {bad[0]:g}: {time_problem(bad[0])}", times="exposure times")
            set_field(self, "times", times)
        check_choice(self.method, METHODS, "method", "method")
        if isinstance(self.align, bool):
            set_field(self, "align", "translation" if self.align else "none")
        check_choice(self.align, ALIGNMENTS, "align", "alignment")
        self._check_exposure_sources()
        set_field(self, "mask", as_path(self.mask))
        set_field(self, "exclude_color", check_tuple(self.exclude_color, 3, "exclude_color", "excluded colour",
                                                     kind=int, what="integer codes R,G,B"))
        set_field(self, "grey_patch", check_tuple(self.grey_patch, 4, "grey_patch", "grey patch", kind=int,
                                                  what="integer pixel coordinates X0,Y0,X1,Y1"))
        if self.exclude_color is not None and not all(0 <= c <= 65535 for c in self.exclude_color):
            raise OptionError(f"{{exclude_color}} {self.exclude_color}: codes must be in 0..255 (8-bit) or "
                              "0..65535 (16-bit)", exclude_color="excluded colour")
        if self.grey_patch is not None:
            x0, y0, x1, y1 = self.grey_patch
            if min(self.grey_patch) < 0 or x1 <= x0 or y1 <= y0:
                raise OptionError(f"{{grey_patch}} {x0},{y0},{x1},{y1}: give X0,Y0,X1,Y1 with 0 <= X0 < X1 and "
                                  "0 <= Y0 < Y1 (the grey patch's corners in pixels)", grey_patch="grey patch")
        check_int(self.samples, "samples", "samples", minimum=10, problem="must be at least 10")
        check_number(self.smoothness, "smoothness", "smoothness", minimum=0.0, optional=True,
                     problem="must be zero or positive")
        check_int(self.bins, "bins", "code bins", minimum=2, problem="must be a power of two")

    def _check_exposure_sources(self) -> None:
        from relightviewer.hdr.raw import WHITE_BALANCES, is_raw
        from relightviewer.hdr.times import MAX_EV_STEP

        if self.ev_step is not None:
            if self.times is not None:
                raise OptionError("{ev_step} and {times} both give the exposures; give one of them",
                                  ev_step="the EV step", times="exposure times")
            check_number(self.ev_step, "ev_step", "the EV step", minimum=0.0, strict=True, maximum=MAX_EV_STEP,
                         problem=f"must be the stops between exposures, 0 < STOPS <= {MAX_EV_STEP:g}")
        check_choice(self.raw_wb, WHITE_BALANCES, "raw_wb", "RAW white balance")
        raw = [is_raw(p) for p in self.images]
        if any(raw) and not all(raw):
            first, other = self.images[raw.index(True)], self.images[raw.index(False)]
            raise InputError(f"{first} is a camera RAW file but {other} is not; merge RAW files with RAW files")

    @property
    def is_raw(self) -> bool:
        """A bracket of camera RAW files (linear: no response to recover)."""
        from relightviewer.hdr.raw import is_raw

        return is_raw(self.images[0])

    def fit_options(self) -> dict:
        """Keyword options of the response fit (``n_samples``, ``smoothness``, ``n_bins``)."""
        from relightviewer.hdr.debevec1997 import DEFAULT_SMOOTHNESS

        smoothness = DEFAULT_SMOOTHNESS if self.smoothness is None else self.smoothness
        return {"n_samples": self.samples, "smoothness": smoothness, "n_bins": self.bins}

    def inputs(self) -> list[Path]:
        """Every file the task reads (for :func:`~relightviewer.imageio.check_outputs`)."""
        return [*self.images, *(p for p in (self.times, self.mask) if isinstance(p, Path))]


@dataclass(frozen=True)
class ResponseOptions(BracketOptions):
    """Options of :func:`run_response`: the bracket, the curve's CSV file and an optional plot."""

    output: Path | None = None
    plot: Path | None = None

    def __post_init__(self):
        super().__post_init__()
        set_field(self, "output", as_path(self.output))
        set_field(self, "plot", as_path(self.plot))
        _check_not_inputs(self, [self.output, self.plot])
        if self.is_raw:
            raise InputError(f"{self.images[0]}: RAW data are linear, there is no response curve to recover; "
                             "merge the bracket with `hdr merge` directly")
        if self.output is not None and self.output.suffix.lower() != ".csv":
            raise InputError(f"{self.output}: the response curve is written as .csv")
        if self.plot is not None and self.plot.suffix.lower() != ".png":
            raise InputError(f"{self.plot}: the plot is written as .png")


@dataclass(frozen=True)
class MergeOptions(BracketOptions):
    """Options of :func:`run_merge`.

    Attributes
    ----------
    response : Path, optional
        A response curve CSV to use instead of recovering one.
    weights : {"noise", "hat", "gaussian", "uniform"}, optional
        Merge weighting (default: noise for debevec1997, gaussian for robertson2003).
    output : Path, optional
        The radiance map to write (.hdr or .exr); None: only return it.
    save_response : Path, optional
        Also save the recovered curve (CSV); not with ``response``.
    deghost : float, optional
        Stops an exposure may differ from the middle one before it is left out at a pixel
        (:func:`relightviewer.hdr.merge.lut_merge`); None: no deghosting.
    """

    response: Path | None = None
    weights: str | None = None
    output: Path | None = None
    save_response: Path | None = None
    deghost: float | None = None

    def __post_init__(self):
        super().__post_init__()
        for name in ("response", "output", "save_response"):
            set_field(self, name, as_path(getattr(self, name)))
        _check_not_inputs(self, [self.output, self.save_response])
        if self.weights is not None:
            check_choice(self.weights, WEIGHTS, "weights", "weights")
        check_number(self.deghost, "deghost", "the deghosting threshold", minimum=0.0, strict=True, maximum=16.0,
                     optional=True, problem="must be the stops an exposure may differ, 0 < STOPS <= 16")
        if self.output is not None and self.output.suffix.lower() not in (".hdr", ".pic", ".exr"):
            raise InputError(f"{self.output}: write the radiance map as .hdr or .exr, "
                             f"not {self.output.suffix.lower() or 'no suffix'}")  # fmt: skip
        if self.save_response is not None and self.save_response.suffix.lower() != ".csv":
            raise InputError(f"{self.save_response}: the response curve is written as .csv")
        if self.is_raw and (self.response is not None or self.save_response is not None):
            raise OptionError(f"{{{'response' if self.response is not None else 'save_response'}}}: "
                              f"{self.images[0]} is RAW, linear data merged without a response curve",
                              response="a given response curve", save_response="saving the response")
        if self.response is not None and self.save_response is not None:
            raise OptionError("{save_response} saves a recovered curve; it cannot be combined with {response}",
                              save_response="saving the response", response="a given response curve")

    def inputs(self) -> list[Path]:
        return [*super().inputs(), *([self.response] if self.response is not None else [])]


def _check_not_inputs(options: BracketOptions, outputs) -> None:
    """An output may not name an input (checked first: it is the costliest mistake)."""
    from relightviewer.imageio import check_outputs

    check_outputs(outputs, options.inputs())


def _check_output_paths(paths) -> None:
    """Every output can be written (its folder exists and is writable, it is no folder) before any
    input is read, so that a bad last output costs no work and leaves nothing behind."""
    import os

    for path in paths:
        if path is None:
            continue
        check_output_folder(path)
        if path.is_dir():
            raise InputError(f"{path}: is a folder; give a file name")
        if path.exists() and not path.is_file():
            continue  # a device or FIFO is written in place
        folder = path.parent if str(path.parent) else Path(".")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise InputError(f"{path}: the folder {folder} is not writable")


@dataclass
class ResponseTaskResult:
    """What :func:`run_response` produced: the curve and the files written."""

    curve: object  # relightviewer.hdr.ResponseCurve
    written: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class MergeTaskResult:
    """What :func:`run_merge` produced.

    merge : :class:`relightviewer.hdr.MergeResult` (``radiance`` (H, W, 3) float32, the curve, counts)
    written : the files written (the radiance map, the saved curve)
    """

    merge: object  # relightviewer.hdr.MergeResult
    written: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def radiance(self) -> np.ndarray:
        """(H, W, 3) float32 relative linear radiance."""
        return self.merge.radiance


def _check_against_stack(options: BracketOptions, stack) -> None:
    """The options that depend on the images: excluded codes within the bit depth, the grey patch
    inside the frame."""
    top = (1 << stack.bit_depth) - 1
    if options.exclude_color is not None and max(options.exclude_color) > top:
        raise OptionError(f"{{exclude_color}} {options.exclude_color}: codes of these {stack.bit_depth}-bit images "
                          f"are 0..{top}", exclude_color="excluded colour")
    if options.grey_patch is not None:
        x0, y0, x1, y1 = options.grey_patch
        h, w = stack.shape
        if x1 > w or y1 > h:
            raise OptionError(f"{{grey_patch}} {x0},{y0},{x1},{y1}: the grey patch must lie inside the {w}x{h} images",
                              grey_patch="grey patch")


def read_bracket(options: BracketOptions, progress: ProgressFn | None = None):
    """Read the exposures, their times and the mask: ``(stack, mask)``.

    ``stack`` is an :class:`~relightviewer.hdr.stack.ExposureStack`; ``mask`` is ``(H, W)`` bool
    (True = never sampled) or None.
    """
    from relightviewer.errors import ShapeMismatchError
    from relightviewer.hdr import as_stack, times_for_files
    from relightviewer.hdr.raw import is_raw, read_raw
    from relightviewer.hdr.times import ev_step_exposures, exif_exposures
    from relightviewer.imageio import read_image, read_ldr

    times = None
    if isinstance(options.times, Path):  # a list file is read (and checked) before any image
        times = times_for_files(options.images, options.times)
    elif options.times is not None:
        times = np.asarray(options.times, dtype=np.float64)
    from relightviewer.imageio.atomic import check_input_file

    for p in (*options.images, *([options.mask] if options.mask is not None else [])):
        check_input_file(p, "an image file")  # all of them before the first is read (a FIFO never blocks)
    images = []
    for k, p in enumerate(options.images):
        report(progress, k / len(options.images), f"reading {p.name}")
        images.append(read_raw(p, options.raw_wb) if is_raw(p) else read_ldr(p))
    note = ""
    if times is None and options.ev_step is not None:
        times, note = ev_step_exposures([im.codes for im in images], options.ev_step, options.images)
    elif times is None:
        times, note = exif_exposures(options.images, *zip(*((im.exposure_time, im.f_number, im.iso)
                                                          for im in images)))
    stack = as_stack(images, times, names=[str(p) for p in options.images])  # RAW: stack.raw set
    stack.note = note
    _check_against_stack(options, stack)
    mask = None
    if options.mask is not None:
        m = read_image(options.mask)
        if m.shape[:2] != stack.shape:
            raise ShapeMismatchError(f"{options.mask}: mask is {m.shape[1]}x{m.shape[0]} but the images are "
                                     f"{stack.shape[1]}x{stack.shape[0]}")  # fmt: skip
        use = m.mean(axis=2) > 0.5  # white = use, black = ignore (as reflectance --mask)
        if options.invert_mask:
            use = ~use
        if not use.any():
            raise InputError(f"{options.mask}: the mask leaves no pixel to sample (white = use; see invert)")
        mask = ~use  # the samplers take True = excluded
    report(progress, 1.0, "read")
    return stack, mask


def run_response(options: ResponseOptions, progress: ProgressFn | None = None) -> ResponseTaskResult:
    """Recover the camera response of the bracket; write its CSV (and plot) when asked."""
    from relightviewer.hdr import plot_response, recover_response, save_response_csv

    _check_output_paths([options.output, options.plot])
    stack, mask = read_bracket(options, sub_range(progress, 0.0, 0.2))
    notes = [stack.note] if stack.note else []
    stack, mask, aligned, box = _align_homography(options, stack, mask, sub_range(progress, 0.2, 0.4))
    notes += [aligned] if aligned else []
    curve = recover_response(stack, method=options.method, mask=mask, exclude_color=options.exclude_color,
                             grey_patch=_in_crop(options.grey_patch, box), align=options.align == "translation",
                             progress=sub_range(progress, 0.2, 1.0), **options.fit_options())  # fmt: skip
    written = []
    if options.output is not None:
        save_response_csv(options.output, curve)
        written.append(options.output)
    if options.plot is not None:
        plot_response(options.plot, curve)
        written.append(options.plot)
    return ResponseTaskResult(curve, written, notes)


def run_merge(options: MergeOptions, progress: ProgressFn | None = None) -> MergeTaskResult:
    """Merge the bracket into a radiance map (recovering the response unless one is given);
    write it, and the recovered curve, when asked.  Progress: reading 0–0.2, merge 0.2–0.95."""
    from relightviewer.hdr import load_response_csv, merge_exposures, save_response_csv
    from relightviewer.imageio import write_image

    _check_output_paths([options.output, options.save_response])
    response = load_response_csv(options.response) if options.response is not None else None
    stack, mask = read_bracket(options, sub_range(progress, 0.0, 0.2))
    weights, method, notes = options.weights, options.method, [stack.note] if stack.note else []
    stack, mask, aligned, box = _align_homography(options, stack, mask, sub_range(progress, 0.2, 0.35))
    fit = options.fit_options() if response is None and stack.raw is None else {}
    result = merge_exposures(stack, method=method, response=response, weights=weights,
                             align=options.align == "translation", mask=mask, exclude_color=options.exclude_color,
                             grey_patch=_in_crop(options.grey_patch, box), deghost=options.deghost,
                             progress=sub_range(progress, 0.35 if aligned else 0.2, 0.95), **fit)
    if aligned:
        notes.append(aligned)
        result.crop = box
    if "raw" in result.info:
        notes.append(_raw_note(result, options))
    written = []
    if options.output is not None:
        write_image(options.output, result.radiance)
        written.append(options.output)
    if options.save_response is not None:
        save_response_csv(options.save_response, result.response)
        written.append(options.save_response)
    report(progress, 1.0, "written" if written else "merged")
    return MergeTaskResult(result, written, notes)


def _in_crop(patch, box):
    """A grey patch given in the input frame, in the frame cropped to ``box`` (None: unchanged)."""
    if patch is None or box is None:
        return patch
    y0, _, x0, _ = box
    return (patch[0] - x0, patch[1] - y0, patch[2] - x0, patch[3] - y0)


def _align_homography(options: BracketOptions, stack, mask, progress):
    """``(stack, mask, note, box)``: the stack warped into its median exposure's frame and cropped to
    ``box = (y0, y1, x0, x1)`` when ``options.align`` is ``"homography"`` (the mask cropped alike),
    else all unchanged, no note and no box."""
    if options.align != "homography":
        return stack, mask, "", None
    from relightviewer.hdr.align_ecc import align_homography, corner_motion

    h, w = stack.shape
    aligned, homographies, box = align_homography(stack, progress)
    y0, y1, x0, x1 = box
    if mask is not None:
        mask = mask[y0:y1, x0:x1]
    motion = corner_motion(homographies, (h, w))
    return aligned, mask, (f"aligned by homographies (blocks, RANSAC, ECC): frame corners moved up to "
                           f"{motion.max():.1f} px "
                           f"({', '.join(f'{m:.1f}' for m in motion)}); cropped to {x1 - x0}x{y1 - y0} at "
                           f"{x0},{y0}"), box


def _raw_note(result, options: MergeOptions) -> str:
    """The line the command prints about a RAW bracket's colour (the merge made it linear sRGB);
    records the white balance in ``result.info``."""
    raw = result.info["raw"]
    wb = "from the grey patch" if raw["from_grey_patch"] else options.raw_wb
    raw["white_balance"] = wb
    clipped = raw["out_of_gamut"]
    extra = f", {clipped} out-of-gamut pixel(s) set to 0 in a channel" if clipped else ""
    return (f"RAW: linear 16-bit data through LibRaw, no response recovery needed; white balance {wb}, "
            f"linear sRGB{extra}")
