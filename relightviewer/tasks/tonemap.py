"""Tone-map an HDR image to an 8-bit picture (``hdr tonemap`` on the command line) with the
viewer's own tone mappers.

The numerics are the GPU's: :func:`relightviewer.render.tonemap.tonemap_reference` is the CPU
mirror of ``shaders/include/tonemap.glsl`` (``LDR = clamp(255·f(H·2^exposure)^(1/gamma), 0, 255)``,
rounded to the nearest code as an 8-bit render target does; ``f`` is the operator), and a GL test
checks the two agree to ±1 code.  ``--exposure auto`` is the viewer's *auto* button: Reinhard's
key-value rule (:func:`relightviewer.exposure.key_value_exposure`, key 0.18, the brightest 1 %
left out).  The image is mapped in row chunks, so memory stays near the input plus the output.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError
from relightviewer.progress import ProgressFn, report
from relightviewer.tasks._common import as_path, check_output_folder, set_field

__all__ = ["OPERATORS", "ALIASES", "EXPOSURE_RANGE", "GAMMA_RANGE", "TonemapOptions", "TonemapTaskResult",
           "run_tonemap", "tonemap_array"]

#: The viewer's tone mappers (:data:`relightviewer.render.settings.TONEMAPS`, the GPU variants).
OPERATORS = ("gamma", "reinhard", "aces", "agx", "ev")  # ev: the false-colour exposure view
#: Other names of an operator: ``thesis`` is the exposure-and-gamma equation of the thesis (``gamma``).
ALIASES = {"thesis": "gamma"}
#: Exposure in stops (an explicit value; ``auto`` is clamped to it too).
EXPOSURE_RANGE = (-40.0, 40.0)
#: Display gamma (the viewer's slider range).
GAMMA_RANGE = (0.1, 10.0)
#: Pixels tone-mapped at once (float64 temporaries of one chunk: ~50 MB).
CHUNK_PIXELS = 1 << 20


@dataclass(frozen=True)
class TonemapOptions:
    """Options of :func:`run_tonemap`.

    Attributes
    ----------
    input : Path
        A linear HDR image (.hdr, .exr).
    output : Path, optional
        The 8-bit picture to write (.png, .jpg, .tif, ...); None: only return it.
    op : str
        One of :data:`OPERATORS` or :data:`ALIASES` (stored as the operator's own name).
    exposure : float or "auto"
        Stops applied before the operator (``H · 2^exposure``), or ``"auto"`` (key value).
    gamma : float
        Display gamma, in :data:`GAMMA_RANGE`.
    """

    input: Path
    output: Path | None = None
    op: str = "gamma"
    exposure: float | str = "auto"
    gamma: float = 2.2

    def __post_init__(self):
        from relightviewer.imageio import HDR_SUFFIXES, LDR_SUFFIXES

        set_field(self, "input", as_path(self.input))
        set_field(self, "output", as_path(self.output))
        from relightviewer.tasks.ldr_output import check_tone  # the checks every tone-mapped output makes

        for name, value in zip(("op", "exposure", "gamma"),
                               check_tone(self.op, self.exposure, self.gamma, op_option="op", with_none=False)):
            set_field(self, name, value)
        if self.input.suffix.lower() not in HDR_SUFFIXES:
            raise InputError(f"{self.input}: tone mapping needs a linear HDR image (.hdr or .exr); "
                             f"{self.input.suffix or 'a name without a suffix'} is not one")  # fmt: skip
        if self.output is not None:
            if self.output.suffix.lower() not in LDR_SUFFIXES:
                got = self.output.suffix or "a name without a suffix"
                raise InputError(f"{self.output}: write the tone-mapped picture as an 8-bit image "
                                 f"({', '.join(LDR_SUFFIXES[:4])}, ...), not {got}")
            from relightviewer.imageio import check_outputs

            check_outputs([self.output], [self.input])


@dataclass
class TonemapTaskResult:
    """What :func:`run_tonemap` produced.

    ldr : (H, W, 3) uint8, the picture
    exposure : the stops applied; auto : True when they were metered
    log_average : the metered geometric-mean luminance (auto only; None for a black image)
    clipped : fraction of pixels with some channel at 255
    repaired : pixels whose non-finite values were set to 0 (NaN) or kept saturated (+Inf)
    written : the files written
    """

    ldr: np.ndarray
    op: str
    exposure: float
    gamma: float
    auto: bool
    log_average: float | None = None
    clipped: float = 0.0
    repaired: int = 0
    written: list[Path] = field(default_factory=list)

    def summary(self) -> str:
        h, w = self.ldr.shape[:2]
        how = "auto" if self.auto else "given"
        if self.auto:
            how = (f"auto, log-average luminance {self.log_average:.4g}" if self.log_average is not None
                   else "auto: the image is black, exposure 0")  # fmt: skip
        return (f"{w}x{h}, {self.op}, exposure {self.exposure:+.2f} EV ({how}), gamma {self.gamma:g}; "
                f"{100 * self.clipped:.2f} % of the pixels clipped at 255")


def tonemap_array(hdr: np.ndarray, exposure: float, gamma: float, op: str,
                  progress: ProgressFn | None = None) -> np.ndarray:
    """``(H, W, 3)`` linear HDR → ``(H, W, 3) uint8`` with the GPU's numerics, in row chunks."""
    from relightviewer.render.tonemap import tonemap_reference

    hdr = np.asarray(hdr)
    h, w = hdr.shape[:2]
    out = np.empty((h, w, 3), dtype=np.uint8)
    rows = max(1, CHUNK_PIXELS // max(w, 1))
    for r0 in range(0, h, rows):
        r1 = min(h, r0 + rows)
        out[r0:r1] = tonemap_reference(hdr[r0:r1, :, :3], exposure, gamma, op)
        report(progress, r1 / h, "tone mapping")
    return out


def run_tonemap(options: TonemapOptions, progress: ProgressFn | None = None) -> TonemapTaskResult:
    """Read the HDR image, meter it when asked, tone-map it and write the picture when asked."""
    import warnings

    from relightviewer.exposure import IGNORE_BRIGHTEST, KEY_VALUE, key_value_exposure
    from relightviewer.hdr.times import HdrWarning
    from relightviewer.imageio import read_image, write_image

    check_output_folder(options.output)
    report(progress, 0.0, f"reading {options.input.name}")
    hdr = read_image(options.input)
    if hdr.ndim != 3 or hdr.shape[2] < 3:
        raise InputError(f"{options.input}: expected an RGB image, got shape {hdr.shape}")
    hdr = hdr[..., :3]
    finite = np.isfinite(hdr)
    repaired = 0
    if not finite.all():
        nan = np.isnan(hdr)
        repaired = int(np.count_nonzero((~finite).any(axis=-1)))
        hdr = np.where(nan, np.float32(0.0), hdr)  # +Inf stays: it saturates; -Inf is clamped to 0
        warnings.warn(f"{options.input}: {repaired} pixel(s) with NaN or infinite values (NaN shown black)",
                      HdrWarning, stacklevel=2)  # fmt: skip
    log_average = None
    if options.exposure == "auto":
        report(progress, 0.1, "metering (key value)")
        metered = key_value_exposure(hdr, KEY_VALUE, IGNORE_BRIGHTEST)  # non-finite pixels are left out
        exposure = 0.0
        if metered is not None:
            exposure = float(np.clip(metered.exposure, *EXPOSURE_RANGE))
            log_average = metered.log_average
    else:
        exposure = float(options.exposure)
    ldr = tonemap_array(hdr, exposure, options.gamma, options.op,
                        None if progress is None else (lambda f, m: progress(0.15 + 0.8 * f, m)))
    clipped = float(np.mean((ldr == 255).any(axis=-1))) if ldr.size else 0.0
    written = []
    if options.output is not None:
        write_image(options.output, ldr, bit_depth=8)
        written.append(options.output)
    report(progress, 1.0, "written" if written else "tone-mapped")
    return TonemapTaskResult(ldr, options.op, exposure, options.gamma, options.exposure == "auto", log_average,
                             clipped, repaired, written)
