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
    the format written by ``relightviewer hdr response``: columns ``z, g_r, g_g, g_b`` with ``z``
    the integer code and ``g`` the natural log of exposure (Debevec & Malik 1997: ``g(z) =
    ln E + ln Δt``); a header line and ``#`` comments are skipped.  Linear value =
    ``exp(g_c(z))`` per channel.  The curve must be non-decreasing.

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

from relightviewer.errors import FormatError, InputError

__all__ = ["Linearizer", "parse_linearize", "read_response_csv", "srgb_to_linear"]


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """sRGB decoding of values in [0, 1] (float32 result)."""
    v = np.asarray(v, np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def read_response_csv(path) -> np.ndarray:
    """Read a response curve CSV (``z, g_r, g_g, g_b``); returns ``(n_codes, 3)`` float64 ``g``.

    Rows must cover the codes ``0 … n−1`` exactly once (any order); a single ``g`` column is
    used for all three channels.

    Raises
    ------
    InputError, FormatError
        Missing file; unparsable rows, missing codes, non-finite or decreasing ``g``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such response curve file")
    rows = []
    for lineno, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        parts = [p.strip() for p in s.replace(";", ",").split(",") if p.strip()]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            if not rows:
                continue  # a header line such as "z,g_r,g_g,g_b"
            raise FormatError(f"{path}:{lineno}: not a number in {line.strip()!r}") from None
        if len(vals) not in (2, 4):
            raise FormatError(f"{path}:{lineno}: expected z,g_r,g_g,g_b (or z,g), got {len(vals)} columns")
        rows.append(vals if len(vals) == 4 else [vals[0], vals[1], vals[1], vals[1]])
    if not rows:
        raise FormatError(f"{path}: no curve rows (expected lines z,g_r,g_g,g_b)")
    a = np.asarray(rows, np.float64)
    z = a[:, 0]
    if not np.all(z == np.round(z)) or z.min() != 0 or len(np.unique(z)) != len(z) or z.max() != len(z) - 1:
        raise FormatError(f"{path}: the z column must list every code 0..N-1 exactly once")
    g = a[np.argsort(z), 1:]
    if not np.all(np.isfinite(g)):
        raise FormatError(f"{path}: the curve has non-finite values")
    dec = np.nonzero(np.diff(g, axis=0) < 0)
    if dec[0].size:
        raise FormatError(
            f"{path}: the response decreases at code {int(dec[0][0]) + 1} (channel {'rgb'[int(dec[1][0])]}); "
            "the curve must be non-decreasing"
        )
    return g


@dataclass(frozen=True)
class Linearizer:
    """A map from LDR codes to linear intensity.

    kind : "none", "srgb", "gamma" or "curve"
    gamma : exponent for ``"gamma"``
    curve : (n_codes, 3) ln-exposure table for ``"curve"``
    source : the spec as given (for messages)
    """

    kind: str
    gamma: float = 1.0
    curve: np.ndarray | None = None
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
        top = int(codes.max()) if codes.size else 0
        if top >= len(self.curve):
            raise InputError(
                f"{self.source}: the response curve covers codes 0..{len(self.curve) - 1} but the image has "
                f"code {top} ({bit_depth}-bit); use a curve for this bit depth"
            )
        lut = np.exp(self.curve).astype(np.float32)  # (n, 3)
        c = codes.shape[-1] if codes.ndim == 3 else 1
        if codes.ndim == 2:
            return lut[codes, 0]
        return np.stack([lut[codes[..., ch], min(ch, 2)] for ch in range(c)], axis=-1)

    def value_of_code(self, code: float, bit_depth: int = 8) -> np.ndarray:
        """Linear value(s) of one code per channel, ``(3,)`` float64 (for thresholds)."""
        top = 2**bit_depth - 1
        if self.kind == "curve":
            k = int(np.clip(code, 0, len(self.curve) - 1))
            return np.exp(self.curve[k])
        v = np.full(3, float(np.clip(code, 0, top)) / top)
        return np.asarray(self(v.astype(np.float32)), np.float64)


def parse_linearize(spec) -> Linearizer:
    """Build a :class:`Linearizer` from ``"none"``, ``"srgb"``, ``"gamma:G"``, a number, or a CSV path."""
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
            raise InputError(f"--linearize {s}: the gamma must be within 0.05..20")
        return Linearizer("gamma", gamma=g, source=s)
    if low.endswith(".csv") or Path(s).is_file():
        return Linearizer("curve", curve=read_response_csv(s), source=s)
    raise InputError(f"--linearize {s!r}: use none, srgb, gamma:G (e.g. gamma:2.2) or a response curve .csv file")
