"""SH irradiance coefficients for engines: Filament's ``sh.txt`` (as ``cmgen`` writes it) and
three.js ``LightProbe`` JSON, from this project's radiance coefficients (:mod:`.sh`).

Filament (``cmgen --sh-shader`` / ``--deploy``: ``sh.txt``)
-----------------------------------------------------------
``cmgen`` (tools/cmgen, ``CubemapSH::computeIrradianceSH3Bands``) writes nine lines::

    (  0.123456789012345,   0.123456789012345,   0.123456789012345); // L00, irradiance, pre-scaled base
    (...); // L1-1, irradiance, pre-scaled base
    ... L10, L11, L2-2, L2-1, L20, L21, L22

``%18.15f`` per channel, band by band, ``m = −l … l`` (index ``l(l+1)+m``, the order of this
project).  The values are *pre-scaled*: ``f_k = (Â_l / π) · C_k² · ∫ L p_k dω`` with the
polynomials ``p_k = 1, y, z, x, yx, yz, 3z²−1, zx, x²−y²`` and ``C_k`` the orthonormal basis
constants, so Filament's shader evaluates ``Σ f_k p_k(n)`` = ``E(n) / π`` (the irradiance over π,
which it multiplies by the diffuse colour) with no constants of its own.  In this project's
terms ``f_k = C_k E_k / π`` — the JSON file's ``"glsl"`` values over π.

Frame: ``cmgen`` maps an equirectangular image with its centre on +Z (column ∝ atan2(x, z),
u = 0.75 → +X, top row +Y) and then *mirrors* the cube map by default (texel at N ← source at
(−N.x, N.y, N.z)).  The two together are a 180° turn about +Y of this project's frame (whose
lat-long centre is −Z): Filament's direction N is our direction (−N.x, N.y, −N.z).  The file
written here is what ``cmgen`` writes for this probe's lat-long (the same sky, the same Filament
world), i.e. ``f_k = s_k C_k E_k / π`` with ``s_k = +1, +1, −1, −1, −1, −1, +1, +1, +1``.
Differences: ``cmgen`` clamps input radiance at 256 (for RGBM) and resamples to a 256² cube;
here nothing is clamped (a sun keeps its power) and the source pixels are integrated directly.

three.js (``THREE.LightProbe``)
-------------------------------
``LightProbe.toJSON()`` gives ``{"metadata": {...}, "object": {"type": "LightProbe", "sh": [27
numbers], "intensity": 1, ...}}``; ``sh`` is ``SphericalHarmonics3.toArray()``: nine RGB
coefficients, coefficient-major (``[c0.r, c0.g, c0.b, c1.r, ...]``).  three.js stores the
*radiance* projection in the basis and order of this project (``getAt``: ``0.282095 c0 +
0.488603 (c1 y + c2 z + c3 x) + 1.092548 (c4 xy + c5 yz + c7 xz) + 0.315392 c6 (3z² − 1) +
0.546274 c8 (x² − y²)``) and evaluates the irradiance with ``Â_l`` itself
(``getIrradianceAt``: ``0.886227 c0 + 2·0.511664 (...)``, then ``BRDF_Lambert`` = albedo/π).
World frame: +Y up, right-handed, the camera looking along −Z — this project's frame, so the
coefficients are copied as they are (windowed by ``w_l`` when a window is asked for).
``new THREE.ObjectLoader().parse(json)`` or ``new THREE.LightProbe().fromJSON(json.object)``
loads it.

References
----------
Filament: ``tools/cmgen/src/CubemapSH.cpp``, ``cmgen.cpp`` (``outputSh``), ``CubemapUtils.cpp``
(``equirectangularToCubemap``, ``mirrorCubemap``).  three.js: ``src/math/SphericalHarmonics3.js``,
``src/lights/LightProbe.js``.
"""

from __future__ import annotations

import json
import math
import re
import uuid
from pathlib import Path

import numpy as np

from relightviewer.diffuse.sh import SH9_BASIS_CONSTANTS, _window_weights, sh_irradiance_coeffs
from relightviewer.errors import FormatError, InputError
from relightviewer.validate import check_sh_coeffs

__all__ = [
    "SH_FORMATS",
    "FILAMENT_SIGNS",
    "filament_coeffs",
    "filament_sh_text",
    "write_filament_sh",
    "read_filament_sh",
    "threejs_lightprobe",
    "write_threejs_lightprobe",
    "read_threejs_lightprobe",
    "filament_to_radiance",
    "write_sh",
]

#: ``--sh-format`` names: this project's JSON, Filament's sh.txt, three.js LightProbe JSON.
SH_FORMATS = ("json", "filament", "threejs")

#: Sign of each order-2 polynomial under (x, y, z) → (−x, y, −z): our frame → Filament's.
FILAMENT_SIGNS = np.array([1.0, 1.0, -1.0, -1.0, -1.0, -1.0, 1.0, 1.0, 1.0])

_NAMES = ("L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22")


def _nine(radiance_coeffs) -> np.ndarray:
    """The order-2 part ``(9, 3)`` of radiance coefficients of any order (zeros above the given)."""
    c = check_sh_coeffs(radiance_coeffs, "SH radiance coefficients")
    out = np.zeros((9, 3))
    k = min(9, c.shape[0])
    out[:k] = c[:k]
    return out


def _windowed(radiance_coeffs, window) -> np.ndarray:
    """Order-2 radiance coefficients with the window's ``w_l`` applied (for the full series)."""
    c = _nine(radiance_coeffs)  # the engines take bands 0-2: the window is chosen for those
    w = _window_weights(c, window)
    return c * w[np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])][:, None]


def filament_coeffs(radiance_coeffs, window=None) -> np.ndarray:
    """Filament's pre-scaled irradiance coefficients ``(9, 3)`` (module docstring)."""
    e = sh_irradiance_coeffs(_windowed(radiance_coeffs, window))
    return FILAMENT_SIGNS[:, None] * SH9_BASIS_CONSTANTS[:, None] * e / math.pi


def filament_sh_text(radiance_coeffs, window=None) -> str:
    """The nine lines of ``sh.txt`` exactly as ``cmgen``'s ``outputSh`` formats them."""
    f = filament_coeffs(radiance_coeffs, window)
    lines = []
    for name, (r, g, b) in zip(_NAMES, f):
        lines.append(f"({r:18.15f}, {g:18.15f}, {b:18.15f}); // {name}, irradiance, pre-scaled base")
    return "\n".join(lines) + "\n"


def write_filament_sh(path, radiance_coeffs, window=None) -> str:
    """Write ``sh.txt`` atomically; returns its text."""
    from relightviewer.imageio import atomic_write_bytes

    text = filament_sh_text(radiance_coeffs, window)
    atomic_write_bytes(Path(path), text.encode("ascii"))
    return text


_LINE = re.compile(r"^\s*\(\s*([-+0-9.eE]+)\s*,\s*([-+0-9.eE]+)\s*,\s*([-+0-9.eE]+)\s*\)\s*;?")


def read_filament_sh(path) -> np.ndarray:
    """Read a ``cmgen`` ``sh.txt``: the pre-scaled coefficients ``(9, 3)`` (lines ``(r, g, b); // …``)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"{path}: not a readable text file ({exc})") from None
    rows = []
    for line in text.splitlines():
        if not line.strip():
            continue
        m = _LINE.match(line)
        if m is None:
            raise FormatError(f"{path}: not a Filament sh.txt line: {line[:60]!r}")
        rows.append([float(v) for v in m.groups()])
    if len(rows) != 9:
        raise FormatError(f"{path}: a Filament sh.txt holds 9 coefficient lines (3 bands), this one {len(rows)}")
    out = np.array(rows)
    if not np.all(np.isfinite(out)):
        raise FormatError(f"{path}: non-finite coefficients")
    return out


def filament_to_radiance(prescaled) -> np.ndarray:
    """Invert :func:`filament_coeffs` (no window): our radiance coefficients ``(9, 3)``."""
    from relightviewer.diffuse.sh import clamped_cosine_coeffs

    f = np.asarray(prescaled, dtype=np.float64)
    a = clamped_cosine_coeffs(2)[np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])]
    return f * math.pi / (FILAMENT_SIGNS * SH9_BASIS_CONSTANTS * a)[:, None]


def threejs_lightprobe(radiance_coeffs, window=None, *, intensity: float = 1.0, name: str = "") -> dict:
    """``LightProbe.toJSON()``'s document for these coefficients (module docstring)."""
    c = _windowed(radiance_coeffs, window)
    obj = {
        "uuid": str(uuid.uuid4()).upper(),
        "type": "LightProbe",
        "layers": 1,
        "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1],
        "up": [0, 1, 0],
        "color": 0xFFFFFF,
        "intensity": float(intensity),
        "sh": [float(v) for v in c.reshape(-1)],
    }
    if name:
        obj["name"] = name
    return {"metadata": {"version": 4.6, "type": "Object", "generator": "relightviewer probe diffuse"},
            "object": obj}


def write_threejs_lightprobe(path, radiance_coeffs, window=None, **kwargs) -> dict:
    """Write the three.js LightProbe JSON atomically; returns the document."""
    from relightviewer.imageio import atomic_write_bytes

    doc = threejs_lightprobe(radiance_coeffs, window, **kwargs)
    atomic_write_bytes(Path(path), (json.dumps(doc, indent=1) + "\n").encode("utf-8"))
    return doc


def read_threejs_lightprobe(path) -> np.ndarray:
    """The radiance coefficients ``(9, 3)`` of a three.js LightProbe JSON (``toJSON`` output or its
    ``object``), times its intensity."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"{path}: not a readable JSON file ({exc})") from None
    obj = doc.get("object", doc) if isinstance(doc, dict) else None
    if not isinstance(obj, dict) or obj.get("type") != "LightProbe" or not isinstance(obj.get("sh"), list):
        raise FormatError(f"{path}: not a three.js LightProbe (object.type 'LightProbe' with 'sh')")
    sh = np.asarray(obj["sh"], dtype=np.float64)
    if sh.shape != (27,) or not np.all(np.isfinite(sh)):
        raise FormatError(f"{path}: a LightProbe's sh holds 27 finite numbers (9 RGB coefficients)")
    return sh.reshape(9, 3) * float(obj.get("intensity", 1.0))


def write_sh(path, radiance_coeffs, fmt: str = "json", window=None, source: dict | None = None) -> dict:
    """Write coefficients in ``fmt`` (:data:`SH_FORMATS`); returns a summary document (for ``json``
    the file's own document)."""
    if fmt == "json":
        from relightviewer.diffuse.sh import write_sh_json

        return write_sh_json(path, radiance_coeffs, window, source)
    from relightviewer.diffuse.sh import sh_json_dict

    doc = sh_json_dict(_nine(radiance_coeffs), window, source)
    if fmt == "filament":
        write_filament_sh(path, radiance_coeffs, window)
    elif fmt == "threejs":
        write_threejs_lightprobe(path, radiance_coeffs, window, name=Path(str((source or {}).get("input", ""))).stem)
    else:
        raise InputError(f"unknown SH format {fmt!r}; choose one of {', '.join(SH_FORMATS)}")
    doc["written_format"] = fmt
    return doc
