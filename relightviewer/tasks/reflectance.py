"""Reflectance maps from photos of a wall through a day, after Weiss (2001) (``reflectance`` on
the command line, *Compute reflectance map* in the GUI)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from relightviewer.errors import InputError, OptionError
from relightviewer.imageio.budget import check_output_size
from relightviewer.progress import ProgressFn, report, sub_range
from relightviewer.tasks._common import (
    as_path,
    as_paths,
    check_choice,
    check_int,
    check_number,
    check_tuple,
    set_field,
)

if TYPE_CHECKING:
    from relightviewer.intrinsic.linearize import Linearizer

__all__ = ["METHODS", "NORMALIZATIONS", "ReflectanceOptions", "ReflectanceTaskResult", "run_reflectance"]

METHODS = ("weiss2001", "median", "max")
NORMALIZATIONS = ("percentile", "white", "input", "none")
#: Most rectification samples per texel side (the adaptive default stops at 16).
MAX_SAMPLES = 32


@dataclass(frozen=True)
class ReflectanceOptions:
    """Options of :func:`run_reflectance`.

    Attributes
    ----------
    images : tuple of Path
        Photos (or folders of photos) of one fixed view under changing light, at least two.
    linearize : Linearizer, optional
        How LDR codes become linear (:func:`relightviewer.tasks.parsing.parse_linearize`); None:
        codes / top code.  HDR inputs are linear.
    mask : Path, optional
        Pixels to use (white) and to ignore (black); ``invert_mask`` swaps them.
    invert_mask : bool
    normalize : {"percentile", "white", "input", "none"}
    albedo, percentile : float
        The scale rule's reflectance at its luminance percentile.
    method : {"weiss2001", "median", "max"}
    min_code, max_code : int
        LDR: codes below / above are excluded (default 1 .. top − 1).
    max_value : float, optional
        HDR: values at or above it are excluded.
    corners : (4, 2) float, optional
        The wall's corners in the photo (top-left, top-right, bottom-right, bottom-left; pixels,
        origin top-left) to rectify the map to a fronto-parallel texture.
    size : (width, height), optional
        The rectified texture's size (default: the quadrilateral's mean edge lengths).
    samples : int, optional
        Rectification: N x N samples per texel (default adaptive).
    output : Path, optional
        The reflectance map to write; None: only return it.
    illumination_dir : Path, optional
        Also write L_t = I_t / R for every photo there (created if missing).
    half : bool
        EXR outputs as float16.
    workers : int, optional
        Threads (default: all CPUs).
    """

    images: tuple[Path, ...]
    linearize: Linearizer | None = None
    mask: Path | None = None
    invert_mask: bool = False
    normalize: str = "percentile"
    albedo: float = 0.8
    percentile: float = 99.0
    method: str = "weiss2001"
    min_code: int = 1
    max_code: int | None = None
    max_value: float | None = None
    corners: tuple[tuple[float, float], ...] | None = None
    size: tuple[int, int] | None = None
    samples: int | None = None
    output: Path | None = None
    illumination_dir: Path | None = None
    half: bool = False
    workers: int | None = None

    def __post_init__(self):
        set_field(self, "images", as_paths(self.images))
        if not self.images:
            raise InputError("need at least 2 photos of the same view, got none")
        for name in ("mask", "output", "illumination_dir"):
            set_field(self, name, as_path(getattr(self, name)))
        check_choice(self.normalize, NORMALIZATIONS, "normalize", "scale rule")
        check_choice(self.method, METHODS, "method", "method")
        check_number(self.albedo, "albedo", "albedo", minimum=0.0, strict=True, problem="must be positive")
        check_number(self.percentile, "percentile", "percentile", minimum=0.0, strict=True, maximum=100.0,
                     problem="must be in (0, 100]")
        check_int(self.min_code, "min_code", "lowest code", minimum=0, problem="must be a non-negative code")
        check_int(self.max_code, "max_code", "highest code", minimum=0, optional=True,
                  problem="must be a non-negative code")
        check_number(self.max_value, "max_value", "largest value", minimum=0.0, strict=True, optional=True,
                     problem="must be positive")
        if self.corners is not None:
            try:
                flat = np.asarray(self.corners, dtype=np.float64).ravel()
            except (TypeError, ValueError):
                flat = np.empty(0)
            if flat.size != 8 or not np.isfinite(flat).all():
                raise OptionError("{corners}: expected 8 finite numbers X1,Y1,...,X4,Y4 (top-left, top-right, "
                                  "bottom-right, bottom-left)", corners="rectify corners")
            set_field(self, "corners", tuple((float(x), float(y)) for x, y in flat.reshape(4, 2)))
        if self.size is not None:
            size = check_tuple(self.size, 2, "size", "texture size", kind=int, what="integers WIDTH,HEIGHT")
            if min(size) < 1:
                raise OptionError(f"{{size}} {size[0]}x{size[1]}: width and height must be positive",
                                  size="texture size")
            set_field(self, "size", size)
            if self.corners is None:
                raise OptionError("{size} is the size of the rectified texture: give {corners} too",
                                  size="a texture size", corners="the rectify corners")
        check_int(self.samples, "samples", "samples per texel", minimum=1, maximum=MAX_SAMPLES, optional=True,
                  problem=f"must be in 1..{MAX_SAMPLES} (N x N samples per texel)")
        if self.size is not None:
            check_output_size(self.size[0] * self.size[1], "size", "texture size",
                              value=f"{self.size[0]}x{self.size[1]}")
        check_int(self.workers, "workers", "threads", minimum=1, optional=True, problem="must be at least 1")


@dataclass
class ReflectanceTaskResult:
    """What :func:`run_reflectance` produced.

    reflectance : (H, W, 3) float32, the map (rectified when corners were given)
    unrectified : (H, W, 3) float32, the map in the photos' frame
    estimate : :class:`relightviewer.intrinsic.weiss2001.ReflectanceResult` (coverage, illumination)
    kind : ``"ldr"`` or ``"hdr"`` inputs
    paths : the photos used, in order
    written : the files written
    """

    reflectance: np.ndarray
    unrectified: np.ndarray
    estimate: object
    kind: str
    paths: list[Path]
    written: list[Path] = field(default_factory=list)


def _illumination_paths(options: ReflectanceOptions, paths: list[Path]) -> list[Path]:
    if options.illumination_dir is None:
        return []
    out = options.output
    suffix = ".hdr" if out is not None and out.suffix.lower() in (".hdr", ".pic") else ".exr"
    stems = [p.stem for p in paths]
    unique = len(set(stems)) == len(stems)
    return [options.illumination_dir / (f"{s}_illum{suffix}" if unique else f"{i:03d}_{s}_illum{suffix}")
            for i, s in enumerate(stems)]  # fmt: skip


#: Rectified textures more than this many times larger (per side) than the wall region they come
#: from are made with a warning: they hold no more detail than the photo.
MAX_RECTIFY_UPSAMPLING = 2.0


def _warn_upsampling(corners, size) -> None:
    """Warn when the texture ``size`` upsamples the corners' quadrilateral above 2× per side."""
    import warnings

    from relightviewer.intrinsic.rectify import default_size

    natural = default_size(corners)  # the quadrilateral's mean edge lengths, photo pixels
    factor = max(size[0] / natural[0], size[1] / natural[1])
    if factor > MAX_RECTIFY_UPSAMPLING:
        keep = (max(1, int(MAX_RECTIFY_UPSAMPLING * natural[0])), max(1, int(MAX_RECTIFY_UPSAMPLING * natural[1])))
        warnings.warn(
            f"the rectified wall region spans about {natural[0]}x{natural[1]} photo pixels: a {size[0]}x{size[1]} "
            f"texture upsamples it {factor:.1f}x and holds no more detail than the photo (at most "
            f"{keep[0]}x{keep[1]} stays within {MAX_RECTIFY_UPSAMPLING:g}x)", stacklevel=3)


def run_reflectance(options: ReflectanceOptions, progress: ProgressFn | None = None) -> ReflectanceTaskResult:
    """Read the photos (LDR codes linearised; black and clipped codes and the mask excluded per
    sample), estimate the reflectance, rectify it when asked and write the outputs.

    Progress: reading 0–0.3, estimate 0.3–0.8, rectification 0.8–0.85, writing 0.85–1.
    """
    from relightviewer.imageio import check_image_outputs, check_outputs, write_image
    from relightviewer.imageio.atomic import check_input_file, make_output_folder
    from relightviewer.intrinsic import estimate_reflectance
    from relightviewer.intrinsic.rectify import default_size, rectify
    from relightviewer.intrinsic.sequence import collect_inputs, load_sequence

    paths = collect_inputs(options.images)
    if len(paths) < 2:
        raise InputError(f"need at least 2 photos of the same view, got {len(paths)}")
    for p in (*paths, *([options.mask] if options.mask is not None else [])):
        check_input_file(p, "an image file")  # all of them before the first is read (a FIFO never blocks)
    corners = None if options.corners is None else np.asarray(options.corners, np.float64)
    size = options.size if options.size is not None or corners is None else default_size(corners)
    if options.size is None and size is not None:  # the texture the corners span must fit the budget
        check_output_size(int(size[0]) * int(size[1]), "corners", "rectify corners",
                          value=f"(a {size[0]}x{size[1]} texture)")
    if corners is not None and options.size is not None:
        _warn_upsampling(corners, size)
    illum_paths = _illumination_paths(options, paths)
    check_outputs([options.output, *illum_paths], [*paths, options.mask], made_folder=options.illumination_dir)
    check_image_outputs([options.output])
    seq = load_sequence(paths, linearize=options.linearize, mask=options.mask, invert_mask=options.invert_mask,
                        min_code=options.min_code, max_code=options.max_code, max_value=options.max_value,
                        progress=sub_range(progress, 0.0, 0.3))  # fmt: skip
    estimate = estimate_reflectance(
        seq.images, seq.mask, method=options.method, normalize=options.normalize, albedo=options.albedo,
        percentile=options.percentile, saturation=seq.saturation, keep_images=bool(illum_paths),
        workers=options.workers, progress=sub_range(progress, 0.3, 0.8),
    )  # fmt: skip
    unrectified = np.asarray(estimate.reflectance, np.float32)
    refl = unrectified
    if corners is not None:
        refl = rectify(unrectified, corners, size, samples=options.samples, progress=sub_range(progress, 0.8, 0.85))
    result = ReflectanceTaskResult(np.asarray(refl, np.float32), unrectified, estimate, seq.kind, list(seq.paths))
    if options.output is not None:
        report(progress, 0.85, f"writing {options.output.name}")
        half = options.half and options.output.suffix.lower() == ".exr"
        write_image(options.output, result.reflectance, **({"half": True} if half else {}))
        result.written.append(options.output)
    if illum_paths:  # made for this command: removed again if it fails (the output transaction)
        make_output_folder(options.illumination_dir)
        half = {"half": True} if options.half and illum_paths[0].suffix == ".exr" else {}
        for t, path in enumerate(illum_paths):
            report(progress, 0.85 + 0.15 * t / len(illum_paths), f"writing {path.name}")
            ill = estimate.illumination(t)
            if corners is not None:
                ill = rectify(ill, corners, size, samples=options.samples)
            write_image(path, ill, **half)
            result.written.append(path)
    report(progress, 1.0, "done")
    return result
