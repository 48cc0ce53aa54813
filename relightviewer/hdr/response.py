"""The recovered camera response: :class:`ResponseCurve`, its CSV file, checks and plot.

A response curve is stored as the **log exposure** ``g(z) = ln f^{-1}(z)`` of Debevec & Malik: a
pixel whose code is ``z`` in an exposure of ``Δt`` seconds saw irradiance ``E`` with
``ln E = g(z) - ln Δt``.  Each colour channel's curve is fixed only up to its own additive
constant; the solvers anchor ``g(z_mid) = 0`` in every channel, which is the *neutral* colour
balance (a pixel with the same mid code in R, G and B is grey).  :meth:`ResponseCurve.balanced`
shifts the channels for a grey patch or a white point.

CSV layout (one header row, one row per code or code bin)::

    z,g_r,g_g,g_b
    0,-5.123,-5.201,-5.087
    ...

``z`` is the input code the row stands for: ``0 .. 255`` for 8-bit input, the bin centre in
16-bit code units (e.g. ``127.5, 383.5, ...``) for binned 16-bit input, so the file alone says
which bit depth it belongs to.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.errors import FormatError, InputError

__all__ = [
    "ResponseCurve",
    "MonotonicityReport",
    "save_response_csv",
    "load_response_csv",
    "plot_response",
    "bin_codes",
    "bin_centres",
]


def bin_centres(n_bins: int, bit_depth: int) -> np.ndarray:
    """Input code each of ``n_bins`` equal bins over a ``bit_depth`` code range stands for.

    Returns ``(n_bins,) float64``; ``arange(n)`` when the bins are single codes.
    """
    top = 2**bit_depth
    if n_bins == top:
        return np.arange(top, dtype=np.float64)
    return (np.arange(n_bins) + 0.5) * (top / n_bins) - 0.5


def bin_codes(codes: np.ndarray, bit_depth: int, n_bins: int) -> np.ndarray:
    """Map integer codes to ``n_bins`` equal bins (``n_bins`` a power of two ≤ 2**bit_depth).

    Returns uint8 when ``n_bins <= 256``, else uint16; same shape as ``codes``.
    """
    shift = bit_depth - int(np.log2(n_bins))
    out = np.right_shift(codes, shift) if shift else codes
    return out.astype(np.uint8 if n_bins <= 256 else np.uint16, copy=False)


@dataclass
class MonotonicityReport:
    """Whether each channel's ``g`` increases strictly over the codes with non-zero weight.

    violations : (3,) int, number of steps ``g[z+1] <= g[z]`` per channel
    worst_drop : (3,) float, the largest ``g[z] - g[z+1]`` (≤ 0 when monotone)
    """

    violations: np.ndarray
    worst_drop: np.ndarray

    @property
    def is_monotone(self) -> bool:
        return bool(np.all(self.violations == 0))

    def __str__(self) -> str:
        if self.is_monotone:
            return "monotone in R, G and B"
        parts = [
            f"{name}: {int(v)} non-increasing step(s), worst drop {d:.3g}"
            for name, v, d in zip("RGB", self.violations, self.worst_drop)
            if v
        ]
        return "NOT monotone — " + "; ".join(parts)


@dataclass
class ResponseCurve:
    """A camera's log-exposure response per channel.

    Attributes
    ----------
    z : (n,) float64
        Input code each row stands for (``0..255``; bin centres for binned 16-bit input).
    g : (n, 3) float64
        ``ln`` exposure (irradiance × seconds, relative units) producing code ``z`` in R, G, B.
    bit_depth : int
        8 or 16: the code range of the images the curve belongs to.
    method : str
        ``"debevec1997"``, ``"robertson2003"``, ``"csv"``, ``"synthetic:<name>"`` ...
    info : dict
        Solver details (samples used, smoothness, iterations, residual).
    """

    z: np.ndarray
    g: np.ndarray
    bit_depth: int = 8
    method: str = "debevec1997"
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.z = np.asarray(self.z, dtype=np.float64)
        self.g = np.asarray(self.g, dtype=np.float64)
        if self.g.ndim == 1:
            self.g = np.repeat(self.g[:, None], 3, axis=1)
        if self.g.shape != (self.z.size, 3):
            raise InputError(f"a response curve needs g of shape ({self.z.size}, 3), got {self.g.shape}")
        if not np.all(np.isfinite(self.g)):
            raise InputError("a response curve must be finite at every code")
        if self.bit_depth not in (8, 16):
            raise InputError(f"bit depth must be 8 or 16, got {self.bit_depth}")

    @property
    def n_codes(self) -> int:
        return int(self.z.size)

    @property
    def linear(self) -> np.ndarray:
        """``exp(g)``: relative exposure per code, ``(n, 3) float64`` (OpenCV's response form)."""
        return np.exp(self.g)

    def lut(self, n_codes: int | None = None) -> np.ndarray:
        """``g`` at every input code ``0 .. 2**bit_depth - 1`` (or ``n_codes`` bins): ``(N, 3) float64``.

        Binned curves are interpolated linearly between bin centres and held at the ends.
        """
        n = 2**self.bit_depth if n_codes is None else int(n_codes)
        if n == self.n_codes:
            return self.g.copy()
        x = bin_centres(n, self.bit_depth)
        return np.stack([np.interp(x, self.z, self.g[:, c]) for c in range(3)], axis=1)

    def monotonicity(self) -> MonotonicityReport:
        """Check that ``g`` rises strictly from code 1 to code ``n - 2`` (the weighted range)."""
        d = np.diff(self.g[1:-1], axis=0)
        return MonotonicityReport(violations=np.sum(d <= 0, axis=0), worst_drop=np.max(-d, axis=0))

    def balanced(self, gains) -> ResponseCurve:
        """Multiply the radiance of each channel by ``gains`` (3 numbers): ``g_c + ln gain_c``."""
        gains = np.asarray(gains, dtype=np.float64).reshape(-1)
        if gains.size != 3 or not np.all(np.isfinite(gains)) or np.any(gains <= 0):
            raise InputError(f"colour-balance gains must be three positive numbers, got {gains.tolist()}")
        info = dict(self.info, gains=gains.tolist())
        return ResponseCurve(self.z, self.g + np.log(gains), self.bit_depth, self.method, info)

    def neutral(self, code: float | None = None) -> ResponseCurve:
        """Shift each channel so ``g(code) = 0`` in R, G and B (default: the middle code)."""
        code = (2**self.bit_depth - 1) / 2.0 if code is None else float(code)
        at = np.array([np.interp(code, self.z, self.g[:, c]) for c in range(3)])
        return ResponseCurve(self.z, self.g - at, self.bit_depth, self.method, dict(self.info))


def save_response_csv(path, curve: ResponseCurve) -> None:
    """Write ``curve`` as CSV (``z,g_r,g_g,g_b``) atomically."""
    from relightviewer.imageio import atomic_write_bytes

    buf = io.StringIO()
    buf.write("z,g_r,g_g,g_b\n")
    integral = np.all(curve.z == np.round(curve.z))
    for z, row in zip(curve.z, curve.g):
        zs = f"{int(z)}" if integral else f"{z:.1f}"
        buf.write(f"{zs},{row[0]:.9g},{row[1]:.9g},{row[2]:.9g}\n")
    atomic_write_bytes(path, buf.getvalue().encode("ascii"))


def load_response_csv(path) -> ResponseCurve:
    """Read a curve written by :func:`save_response_csv` (or any CSV with those four columns).

    Raises :class:`FormatError` naming the file and the line for anything malformed.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such response-curve file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"{path}: cannot read as a text CSV file ({exc})") from exc
    rows = [r for r in csv.reader(line for line in text.splitlines() if not line.lstrip().startswith("#"))]
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise FormatError(f"{path}: empty response-curve file")
    header = [h.strip().lower() for h in rows[0]]
    if header[:4] != ["z", "g_r", "g_g", "g_b"]:
        raise FormatError(f"{path}: expected the header z,g_r,g_g,g_b, found {','.join(rows[0])}")
    data = []
    for lineno, r in enumerate(rows[1:], start=2):
        try:
            vals = [float(v) for v in r[:4]]
        except ValueError:
            raise FormatError(f"{path}: line {lineno}: not four numbers: {','.join(r)}") from None
        if len(vals) < 4:
            raise FormatError(f"{path}: line {lineno}: expected 4 columns, found {len(vals)}")
        data.append(vals)
    arr = np.array(data, dtype=np.float64)
    if arr.shape[0] < 3:
        raise FormatError(f"{path}: a response curve needs at least 3 rows, found {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise FormatError(f"{path}: contains NaN or infinite values")
    z = arr[:, 0]
    if np.any(np.diff(z) <= 0):
        raise FormatError(f"{path}: the z column must increase strictly")
    bit_depth = 8 if z[-1] <= 255 else 16
    if z[0] < 0 or z[-1] > 2**bit_depth - 1:
        raise FormatError(f"{path}: z values outside the code range 0..{2**bit_depth - 1}")
    return ResponseCurve(z, arr[:, 1:4], bit_depth=bit_depth, method="csv", info={"file": str(path)})


def plot_response(path, curve: ResponseCurve, size: tuple[int, int] = (640, 420), title: str | None = None):
    """Draw ``g(z)`` for R, G, B into a PNG with Pillow (no matplotlib needed); written atomically."""
    from PIL import Image, ImageDraw, ImageFont

    from relightviewer.imageio import write_image

    width, height = size
    im = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(im)
    font = ImageFont.load_default()
    left, right, top, bottom = 60, 20, 30, 45
    pw, ph = width - left - right, height - top - bottom
    g = curve.g[1:-1] if curve.n_codes > 3 else curve.g
    z = curve.z[1:-1] if curve.n_codes > 3 else curve.z
    gmin, gmax = float(g.min()), float(g.max())
    if gmax - gmin < 1e-9:
        gmax = gmin + 1.0
    zmax = float(2**curve.bit_depth - 1)

    def xy(zz, gg):
        return left + pw * zz / zmax, top + ph * (1.0 - (gg - gmin) / (gmax - gmin))

    draw.rectangle([left, top, left + pw, top + ph], outline=(0, 0, 0))
    for k in range(5):
        zz = zmax * k / 4
        x, _ = xy(zz, gmin)
        draw.line([x, top + ph, x, top + ph + 4], fill=(0, 0, 0))
        draw.text((x - 10, top + ph + 6), f"{zz:.0f}", fill=(0, 0, 0), font=font)
        gg = gmin + (gmax - gmin) * k / 4
        _, y = xy(0, gg)
        draw.line([left - 4, y, left, y], fill=(0, 0, 0))
        draw.text((4, y - 6), f"{gg:.2f}", fill=(0, 0, 0), font=font)
    colours = [(210, 30, 30), (20, 150, 40), (30, 60, 220)]
    for c in range(3):
        pts = [xy(a, b) for a, b in zip(z, g[:, c])]
        draw.line(pts, fill=colours[c], width=2)
    draw.text((left + pw / 2 - 40, height - 18), "pixel code z", fill=(0, 0, 0), font=font)
    draw.text((left, 8), title or f"ln exposure g(z), {curve.method}", fill=(0, 0, 0), font=font)
    write_image(path, np.asarray(im))
