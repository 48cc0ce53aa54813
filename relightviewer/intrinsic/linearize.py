"""Linearising LDR pixel codes before a reflectance estimate.

:func:`relightviewer.imageio.read_image` returns LDR codes scaled to [0, 1] *without*
linearisation.  Weiss's model ``I = R · L`` is multiplicative in *linear* intensity.  A pure
power law keeps it multiplicative (``(R L)^γ = R^γ L^γ``) so the estimate from raw codes is
``R^(1/γ)``, a gamma-encoded reflectance; linearising first gives a linear reflectance texture
(the project's convention for float images).  Choices (``spec``):

``"none"``
    codes / max, as read (the default of the library and the CLI);
``"srgb"``
    the IEC 61966-2-1 sRGB decoding curve (camera JPEGs are close to it);
``"gamma:G"`` (or a number ``G``)
    ``v ** G``;
a path to a ``.csv`` response curve
    the format written by ``relightviewer hdr response`` (read by
    :func:`relightviewer.hdr.load_response_csv`): columns ``z, g_r, g_g, g_b`` with ``z`` the
    code and ``g`` the natural log of exposure (Debevec & Malik 1997: ``g(z) = ln E + ln Δt``).
    Linear value = ``exp(g_c(z))`` per channel.

Which samples are unusable (code 0, the top code) is decided on the codes, not on the
linearised values (see the CLI), so a curve need not be monotone at its ends.

References
----------
.. [1] IEC 61966-2-1:1999, sRGB.
.. [2] P. Debevec, J. Malik, "Recovering high dynamic range radiance maps from photographs",
   SIGGRAPH 1997.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError, OptionError

__all__ = ["Linearizer", "parse_linearize", "read_response_csv", "srgb_to_linear"]


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """sRGB decoding of values in [0, 1] (float32 result)."""
    v = np.asarray(v, np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def read_response_csv(path) -> tuple[np.ndarray, int]:
    """Read a response curve CSV through :func:`relightviewer.hdr.load_response_csv`.

    Returns
    -------
    lut : (2**bit_depth, 3) float32
        Linear relative exposure ``exp(g)`` at every code (binned curves interpolated).
    bit_depth : int
        8 or 16, the code range the curve belongs to.
    """
    from relightviewer.hdr.response import load_response_csv

    curve = load_response_csv(path)
    return np.exp(curve.lut()).astype(np.float32), int(curve.bit_depth)


@dataclass(frozen=True)
class Linearizer:
    """A map from LDR codes to linear intensity.

    kind : "none", "srgb", "gamma" or "curve"
    gamma : exponent for ``"gamma"``
    lut : (2**bit_depth, 3) float32 linear values per code, for ``"curve"``
    bit_depth : the curve's code range (8 or 16)
    source : the spec as given (for messages)
    """

    kind: str
    gamma: float = 1.0
    lut: np.ndarray | None = None
    bit_depth: int = 8
    source: str = "none"

    def __call__(self, image: np.ndarray, codes: np.ndarray | None = None, bit_depth: int = 8) -> np.ndarray:
        """Linearise ``image`` (codes scaled to [0, 1]); ``codes`` are needed for a curve."""
        if self.kind == "none":
            return np.asarray(image, np.float32)
        if self.kind == "srgb":
            return srgb_to_linear(image)
        if self.kind == "gamma":
            return (np.asarray(image, np.float32) ** np.float32(self.gamma)).astype(np.float32)
        if codes is None:
            codes = np.round(np.asarray(image, np.float64) * (2**bit_depth - 1)).astype(np.int64)
        if bit_depth != self.bit_depth:
            raise InputError(
                f"{self.source}: the response curve is for {self.bit_depth}-bit images, this image is {bit_depth}-bit"
            )
        codes = np.asarray(codes)
        if codes.ndim == 2:
            return self.lut[codes, 1]
        return np.stack([self.lut[codes[..., ch], min(ch, 2)] for ch in range(codes.shape[-1])], axis=-1)


def parse_linearize(spec) -> Linearizer:
    """Build a :class:`Linearizer` from ``"none"``, ``"srgb"``, ``"gamma:G"``, a number, or a CSV path.

    A bad spec raises :class:`~relightviewer.errors.OptionError` about option ``linearize``
    (``--linearize`` on the command line, the dialog's field in the GUI).
    """
    if spec is None:
        return Linearizer("none")
    if isinstance(spec, int | float):
        spec = f"gamma:{spec}"
    s = str(spec).strip()
    low = s.lower()
    if low in ("none", "linear", ""):
        return Linearizer("none", source=s)
    if low == "srgb":
        return Linearizer("srgb", source=s)
    num = low[6:] if low.startswith("gamma:") or low.startswith("gamma=") else low
    try:
        g = float(num)
    except ValueError:
        g = None
    if g is not None:
        if not (np.isfinite(g) and 0.05 <= g <= 20.0):
            raise OptionError(f"{{linearize}} {s}: the gamma must be within 0.05..20", linearize="linearisation")
        return Linearizer("gamma", gamma=g, source=s)
    if low.endswith(".csv") or Path(s).is_file():
        lut, depth = read_response_csv(s)
        return Linearizer("curve", lut=lut, bit_depth=depth, source=s)
    raise OptionError(f"{{linearize}} {s!r}: use none, srgb, gamma:G (e.g. gamma:2.2) or a response curve .csv file",
                      linearize="linearisation")
