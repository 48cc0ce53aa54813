"""8-bit outputs of linear data: tone-mapped with an exposure, never clipped (#16 §4, #17 item 3).

Every command that writes a probe, an irradiance map or a glossy level can write it as an 8-bit
picture (``.png``, ``.jpg``, ``.tif`` ...).  Linear radiance clipped to [0, 1] burns a sky with a
sun out (21 % of a park probe at 255), so such an output is tone-mapped the way ``hdr tonemap``
and the viewer do it, with the same numerics (:func:`relightviewer.tasks.tonemap.tonemap_array`,
the CPU mirror of the GPU's tone mappers):

``code = rint(255 · f(H · 2^exposure)^(1/gamma))``, ``f`` the operator.

A :class:`ToneMapping` says how (operator, exposure in stops or ``"auto"``, gamma); the command
line adds ``--exposure EV|auto``, ``--tonemap OP`` and ``--gamma G`` with
:func:`add_tone_arguments` and reads them with :func:`tone_from_args`, the same for every
command.  ``auto`` is the viewer's *auto* button: Reinhard's key-value rule
(:func:`relightviewer.exposure.key_value_exposure`, key 0.18, the brightest 1 % left out),
metered on the pixels written (all six faces together, one exposure for every level of a set).
The default operator is ``reinhard``: the thesis's plain exposure-and-gamma equation (``gamma``,
alias ``thesis``) with auto exposure still puts 3–38 % of the shared 1k probes at 255, Reinhard's
curve < 0.5 %.  ``--tonemap none`` writes the values clipped to [0, 1] as before (for data that
is already display-referred).  HDR outputs (``.hdr``, ``.exr``, ``.pfm``) are never tone-mapped.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from relightviewer.errors import OptionError
from relightviewer.tasks._common import check_number, set_field

if TYPE_CHECKING:  # numpy is imported when an image is mapped: the command line is built without it
    import numpy as np

__all__ = ["DEFAULT_OP", "tone_operators", "check_tone", "ToneMapping", "AppliedTone", "is_ldr_output",
           "tonemap_output", "add_tone_arguments", "tone_from_args"]

#: The operator 8-bit probe outputs use unless told otherwise (see the module doc for why).
DEFAULT_OP = "reinhard"



def tone_operators() -> tuple[str, ...]:
    """Every ``--tonemap`` value: the viewer's tone mappers
    (:data:`relightviewer.render.settings.TONEMAPS`), ``thesis`` (= ``gamma``, as ``hdr tonemap``
    names it) and ``none`` (clip).  A function: the command line is built without numpy."""
    from relightviewer.render.settings import TONEMAPS
    from relightviewer.tasks.tonemap import ALIASES

    return (*TONEMAPS, *ALIASES, "none")


def check_tone(op: str, exposure, gamma, *, op_option: str = "tonemap",
               with_none: bool = True) -> tuple[str, float | str, float]:  # fmt: skip
    """The checked ``(operator, exposure, gamma)`` of every tone-mapped output (``hdr tonemap``'s
    too): an operator of :func:`tone_operators` (an alias becomes the operator's own name;
    ``none`` only ``with_none``), ``"auto"`` or stops in the exposure range, a gamma in range.
    OptionErrors name ``op_option`` (the tone mapper's option), ``exposure`` and ``gamma``."""
    from relightviewer.tasks.tonemap import ALIASES, EXPOSURE_RANGE, GAMMA_RANGE

    choices = tone_operators() if with_none else tone_operators()[:-1]
    if op not in choices:
        raise OptionError(f"{{{op_option}}} {op!r}: must be one of {', '.join(choices)}", **{op_option: "tone mapper"})
    if exposure != "auto":
        lo, hi = EXPOSURE_RANGE
        exposure = check_number(exposure, "exposure", "exposure", minimum=lo, maximum=hi,
                                problem=f"must be 'auto' or stops in {lo:g} .. {hi:g}")
    lo, hi = GAMMA_RANGE
    gamma = check_number(gamma, "gamma", "gamma", minimum=lo, maximum=hi, problem=f"must lie in {lo:g} .. {hi:g}")
    return ALIASES.get(op, op), exposure, gamma


@dataclass(frozen=True)
class ToneMapping:
    """How a linear image becomes an 8-bit output.

    Attributes
    ----------
    op : str
        One of :func:`tone_operators` (an alias is stored as the operator's own name); ``"none"``
        clips the values to [0, 1] without exposure or gamma.
    exposure : float or "auto"
        Stops applied before the operator (``H · 2^exposure``), or ``"auto"`` (key value).
    gamma : float
        Display gamma.
    """

    op: str = DEFAULT_OP
    exposure: float | str = "auto"
    gamma: float = 2.2

    def __post_init__(self):
        for name, value in zip(("op", "exposure", "gamma"), check_tone(self.op, self.exposure, self.gamma)):
            set_field(self, name, value)

    def resolve(self, image: np.ndarray, max_samples: int = 1 << 18) -> AppliedTone:
        """The exposure this mapping uses on ``image`` (``(..., 3)``, metered when ``auto`` on a
        regular grid of at most ``max_samples`` pixels, :func:`relightviewer.exposure.key_value_exposure`)."""
        import numpy as np

        from relightviewer.exposure import IGNORE_BRIGHTEST, KEY_VALUE, key_value_exposure
        from relightviewer.tasks.tonemap import EXPOSURE_RANGE

        if self.op == "none":
            return AppliedTone("none", 0.0, 1.0, False)
        if self.exposure != "auto":
            return AppliedTone(self.op, float(self.exposure), self.gamma, False)
        image = np.asarray(image)
        found = key_value_exposure(image.reshape(-1, image.shape[-2], image.shape[-1]), KEY_VALUE, IGNORE_BRIGHTEST,
                                   max_samples)  # fmt: skip
        if found is None:  # a black image: nothing to meter
            return AppliedTone(self.op, 0.0, self.gamma, True)
        return AppliedTone(self.op, float(np.clip(found.exposure, *EXPOSURE_RANGE)), self.gamma, True,
                           found.log_average)  # fmt: skip


@dataclass(frozen=True)
class AppliedTone:
    """The tone mapping an 8-bit output was written with (what :meth:`describe` prints).

    ``exposure`` is in stops (metered when ``auto``; ``log_average`` is then the geometric-mean
    luminance it metered, None for a black image); ``clipped`` the fraction of pixels with a
    channel at 255 once applied.
    """

    op: str
    exposure: float
    gamma: float
    auto: bool
    log_average: float | None = None
    clipped: float | None = None

    def describe(self) -> str:
        """``"reinhard, exposure +0.64 EV (auto, log-average luminance 0.0912), gamma 2.2; 0.01 % at 255"``."""
        at = "" if self.clipped is None else f"; {100 * self.clipped:.2f} % of the pixels at 255"
        if self.op == "none":
            return f"no tone mapping (values clipped to [0, 1]){at}"
        how = "given"
        if self.auto:
            how = (f"auto, log-average luminance {self.log_average:.4g}" if self.log_average is not None
                   else "auto: the image is black")  # fmt: skip
        return f"tone-mapped {self.op}, exposure {self.exposure:+.2f} EV ({how}), gamma {self.gamma:g}{at}"

    def apply(self, image: np.ndarray) -> tuple[np.ndarray, AppliedTone]:
        """``image`` ``(..., 3)`` linear → float32 levels ``code / 255`` (written back to exactly
        these codes by :func:`relightviewer.imageio.write_ldr`), and self with ``clipped`` set."""
        from dataclasses import replace

        import numpy as np

        from relightviewer.tasks.tonemap import tonemap_array

        image = np.asarray(image, dtype=np.float32)
        if self.op == "none":
            levels = np.clip(image, 0.0, 1.0)
            clipped = float(np.mean((levels >= 1.0).any(axis=-1))) if levels.size else 0.0
            return levels, replace(self, clipped=clipped)
        flat = image.reshape(-1, image.shape[-2], image.shape[-1])
        codes = tonemap_array(flat, self.exposure, self.gamma, self.op).reshape(*image.shape[:-1], 3)
        # the false-colour view ('ev') paints stops, its 255s are colours, not clipping
        clipped = None if self.op == "ev" else float(np.mean((codes == 255).any(axis=-1))) if codes.size else 0.0
        return codes.astype(np.float32) * np.float32(1.0 / 255.0), replace(self, clipped=clipped)


def is_ldr_output(path) -> bool:
    """Whether ``path``'s suffix makes it an 8-bit picture (:data:`relightviewer.imageio.LDR_SUFFIXES`)."""
    from relightviewer.imageio import LDR_SUFFIXES

    return path is not None and Path(path).suffix.lower() in LDR_SUFFIXES


def tonemap_output(path, image: np.ndarray, tone: ToneMapping | None = None,
                   exposure_of: np.ndarray | None = None) -> tuple[np.ndarray, AppliedTone | None]:  # fmt: skip
    """What to write to ``path``: ``image`` itself for an HDR output (and None), or its
    tone-mapped levels for an 8-bit one and the :class:`AppliedTone` used.

    ``exposure_of`` meters the auto exposure on another image (a set of files sharing one
    exposure: the source probe of glossy levels); by default ``image`` itself is metered.
    """
    if not is_ldr_output(path):
        return image, None
    tone = tone or ToneMapping()
    return tone.resolve(image if exposure_of is None else exposure_of).apply(image)


# --- the command line: one set of options for every command that writes 8-bit pictures ---------------------------

def add_tone_arguments(parser: argparse.ArgumentParser, *, gamma: bool = True) -> None:
    """Add ``--exposure``, ``--tonemap`` (and ``--gamma``) in one group; all default to None
    (:func:`tone_from_args` then gives the defaults of :class:`ToneMapping`)."""
    group = parser.add_argument_group(
        "8-bit outputs (.png, .jpg, .tif)",
        "linear values are tone-mapped as `hdr tonemap` and the viewer do: "
        "code = 255 * f(H * 2^exposure)^(1/gamma); the output says which exposure was used")
    group.add_argument("--exposure", metavar="EV|auto",
                       help="stops applied before the tone mapper, or auto (key value 0.18 metered on the pixels "
                            "written, the brightest 1%% left out; default)")
    group.add_argument("--tonemap", metavar="OP",
                       help=f"tone mapper: reinhard (default), thesis (= gamma: the thesis's exposure and gamma, "
                            f"clips bright skies), aces, agx, or none (clip to [0, 1]); default {DEFAULT_OP}")
    if gamma:
        group.add_argument("--gamma", metavar="G", help="display gamma, 0.1 .. 10 (default 2.2)")


def tone_from_args(args) -> ToneMapping | None:
    """The :class:`ToneMapping` the options of :func:`add_tone_arguments` ask for; None when
    none was given (a task then uses its default)."""
    from relightviewer.tasks.parsing import parse_exposure, parse_number

    given = {}
    if getattr(args, "tonemap", None) is not None:
        given["op"] = args.tonemap.strip().lower()
    if getattr(args, "exposure", None) is not None:
        given["exposure"] = parse_exposure(args.exposure)
    if getattr(args, "gamma", None) is not None:
        given["gamma"] = parse_number(args.gamma, "gamma", "gamma")
    return ToneMapping(**given) if given else None
