"""One array-validation policy for the numeric API: dtype, shape and NaN/inf, checked once.

Every public function that takes an image, a light probe, an irradiance map or SH coefficients
passes it through one of these checks **once**, at its entry; what it calls inside trusts the
result (a private ``_f`` next to the public ``f``, or ``finite="allow"``), so a probe is scanned
for NaN/inf once per call chain, not once per helper.  A caller that has already validated an
array (the renderer validates a probe when it is set) passes ``finite="allow"`` to the public
functions that offer it (:func:`relightviewer.probe.convert.convert_probe`,
:func:`relightviewer.diffuse.sh.sh_project`, :func:`relightviewer.diffuse.compute_irradiance`,
:func:`relightviewer.lighting.blend.blend_probes` …).

Dtype policy (arrays given to the numeric API)
----------------------------------------------
Files are read by :mod:`relightviewer.imageio`, which scales integer *codes* to [0, 1] — the only
place integers are rescaled (shared/DESIGN.md).  Arrays handed to functions are taken as values:

=====================  =======================================================================
input dtype            result
=====================  =======================================================================
float32                kept (no copy)
float16                promoted to float32
float64                float32 (``dtype=np.float32``, the default: images and probes ready to
                       upload), or kept (``dtype=None``: functions that accumulate in float64 —
                       SH projection, exact irradiance, blends), or float64 (``dtype=np.float64``)
signed / unsigned int  accepted and converted to float **by value** (a probe of integer radiance
                       is still radiance: 255 stays 255, nothing is rescaled); float32 unless
                       ``dtype=np.float64``
bool, complex,         rejected with :class:`~relightviewer.errors.InputError` naming the input
object, str, ...
=====================  =======================================================================

The one exception is an exposure bracket (:mod:`relightviewer.hdr`): there the integers *are*
the data (camera codes whose response is being recovered), so ``uint8``/``uint16`` codes are
required and float images refused (:func:`relightviewer.hdr.stack.as_stack`).

Shapes
------
Images are ``(H, W, 3)`` channel last; probes are in one of the layouts of
:mod:`relightviewer.probe.convert` (lat-long ``(H, 2H, 3)``, cube ``(6, N, N, 3)``, …).  A fourth
channel is alpha and is dropped.  Wrong shapes raise :class:`~relightviewer.errors.ShapeMismatchError`
(``"probe B must be a lat-long (H, 2H, 3) array, got shape (8, 12, 3)"``), empty (0-size) arrays
:class:`~relightviewer.errors.InputError` (``"probe is empty (shape (0, 0, 3))"``).

Non-finite values (``finite=``)
-------------------------------
``"raise"``
    :class:`~relightviewer.errors.InputError` naming the input and the count of bad values:
    ``"probe 'park': 12 non-finite values (NaN or inf)"``.  The default for every kind of input:
    radiance (probes, photographs, irradiance maps), SH coefficients, textures, vertex data,
    gradient fields.  Never silently propagated (DESIGN.md).
``"repair"``
    NaN and ±inf become 0 in a copy, with a :class:`RuntimeWarning` naming the input and the
    count (``"texture: 3 non-finite values (NaN or inf) set to 0"``): for display data a viewer
    would rather show than refuse (a base texture).
``"allow"``
    No scan: the caller has validated this array already (or NaN marks missing samples, as in
    the Weiss log-derivative stacks).

The scan is :func:`count_nonfinite`: chunked ``np.isfinite`` (about 5 ms for a 4096×2048 RGB
float32 probe), counting only when something is wrong; integer arrays are not scanned.
"""

from __future__ import annotations

import math
import numbers
import warnings

import numpy as np

from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.probe.layouts import CUBE_FILE_LAYOUTS, DISK_LAYOUTS

__all__ = [
    "FINITE_POLICIES",
    "PROBE_LAYOUTS",
    "real_array",
    "as_float",
    "count_nonfinite",
    "check_finite",
    "check_array",
    "check_image",
    "check_latlong",
    "check_probe",
    "check_cube",
    "check_layout",
    "probe_size",
    "check_sh_coeffs",
    "check_number",
    "check_weight",
    "check_int",
]

#: Values of the ``finite=`` argument (module docstring).
FINITE_POLICIES = ("raise", "repair", "allow")

#: Probe layout names (:mod:`relightviewer.probe.convert`'s table): lat-long, the two disks, the
#: GL cube and its six-file form, then the cube file layouts (crosses, strip).
PROBE_LAYOUTS = ("latlong", *DISK_LAYOUTS, "cube", "faces", *CUBE_FILE_LAYOUTS)

_CHUNK = 1 << 20  # elements per isfinite pass: the bool temporary stays in cache


def real_array(a, name: str = "array") -> np.ndarray:
    """``a`` as an array of real numbers (float or integer), unconverted; InputError otherwise."""
    try:
        arr = np.asarray(a)
    except (ValueError, TypeError) as exc:  # ragged nested lists
        raise InputError(f"{name} is not a rectangular array of numbers ({exc})") from None
    if arr.dtype.kind not in "fiu":
        raise InputError(f"{name} must hold real numbers (float or integer), not {_dtype_text(arr.dtype)}")
    return arr


def _dtype_text(dtype: np.dtype) -> str:
    kind = {"b": "bool", "c": "complex", "O": "Python objects", "U": "text", "S": "bytes"}.get(dtype.kind)
    return f"{kind} ({dtype})" if kind and kind != str(dtype) else str(dtype)


def _to_float(arr: np.ndarray, dtype) -> np.ndarray:
    """The dtype policy on an array that :func:`real_array` accepted."""
    if dtype is None:
        if arr.dtype == np.float32 or arr.dtype == np.float64:
            return arr
        return arr.astype(np.float64 if arr.dtype.kind == "f" and arr.dtype.itemsize > 8 else np.float32)
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.float64):
        raise ValueError(f"dtype must be float32, float64 or None, not {dtype}")  # programming error
    with np.errstate(over="ignore"):  # float64 beyond float32's range: inf, reported by the scan
        return arr.astype(dtype, copy=False)


def as_float(a, name: str = "array", *, dtype=np.float32) -> np.ndarray:
    """``a`` converted by the dtype policy (module docstring); no shape or finiteness check.

    Parameters
    ----------
    a : array_like
        Real numbers.
    name : str
        How messages name the input (``"probe 'park'"``).
    dtype : np.float32, np.float64 or None
        ``None`` keeps float32/float64 as they are (float16 and integers become float32).
    """
    return _to_float(real_array(a, name), dtype)


def count_nonfinite(a: np.ndarray) -> int:
    """Number of NaN / ±inf entries of ``a`` (0 for integer arrays); one chunked pass when clean."""
    a = np.asarray(a)
    if a.dtype.kind not in "fc":
        return 0
    if not a.flags.c_contiguous:
        finite = np.isfinite(a)
        return 0 if finite.all() else int(a.size - np.count_nonzero(finite))
    flat = a.reshape(-1)
    for i in range(0, flat.size, _CHUNK):
        if not np.isfinite(flat[i : i + _CHUNK]).all():
            return int(flat.size - np.count_nonzero(np.isfinite(flat)))
    return 0


# the scan every check uses (tests count its calls)
_count_nonfinite = count_nonfinite


def check_finite(a: np.ndarray, name: str = "array", finite: str = "raise", *, stacklevel: int = 2) -> np.ndarray:
    """Apply a non-finite policy to ``a``: returns ``a`` (or its repaired copy).

    Parameters
    ----------
    a : ndarray
    name : str
        How messages name the input.
    finite : {"raise", "repair", "allow"}
        See the module docstring.
    stacklevel : int
        Of the ``"repair"`` warning, counted from the caller of this function.

    Raises
    ------
    InputError
        ``finite="raise"`` and ``a`` holds NaN or ±inf: ``"<name>: <n> non-finite values (NaN or inf)"``.
    """
    if finite not in FINITE_POLICIES:
        raise ValueError(f"finite must be one of {', '.join(FINITE_POLICIES)}, not {finite!r}")
    if finite == "allow":
        return a
    bad = _count_nonfinite(a)
    if bad == 0:
        return a
    what = f"{bad} non-finite value{'s' if bad != 1 else ''} (NaN or inf)"
    if finite == "raise":
        raise InputError(f"{name}: {what}")
    warnings.warn(f"{name}: {what} set to 0", RuntimeWarning, stacklevel=stacklevel + 1)
    return np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0)


def check_array(
    a,
    name: str = "array",
    *,
    ndim: int | None = None,
    dtype=np.float32,
    finite: str = "raise",
    allow_empty: bool = False,
) -> np.ndarray:
    """A float array of ``ndim`` dimensions (any shape): the dtype and finiteness policies.

    Raises ShapeMismatchError for the wrong number of dimensions, InputError for a dtype outside
    the policy, an empty array (unless ``allow_empty``) or non-finite values (``finite="raise"``).
    """
    arr = real_array(a, name)
    if ndim is not None and arr.ndim != ndim:
        raise ShapeMismatchError(f"{name} must be a {ndim}-D array, got shape {arr.shape}")
    if arr.size == 0 and not allow_empty:
        raise InputError(f"{name} is empty (shape {arr.shape})")
    return check_finite(_to_float(arr, dtype), name, finite, stacklevel=2)


def _rgb(arr: np.ndarray, channel_axis_ndim: int) -> np.ndarray:
    """Drop an alpha channel: ``(..., 4) -> (..., 3)`` (a view)."""
    return arr[..., :3] if arr.ndim == channel_axis_ndim and arr.shape[-1] == 4 else arr


def check_image(a, name: str = "image", *, dtype=np.float32, finite: str = "raise") -> np.ndarray:
    """An ``(H, W, 3)`` float image (an ``(H, W, 4)`` one loses its alpha), checked once.

    Parameters
    ----------
    a : (H, W, 3) or (H, W, 4) array_like
        Real numbers (dtype policy of the module docstring).
    name : str
        How messages name the input.
    dtype : np.float32 (default), np.float64 or None (keep float32/float64)
    finite : {"raise", "repair", "allow"}

    Returns
    -------
    (H, W, 3) ndarray
        A view of ``a`` when nothing needed converting.
    """
    arr = real_array(a, name)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ShapeMismatchError(f"{name} must be an (H, W, 3) image, got shape {arr.shape}")
    if arr.size == 0:
        raise InputError(f"{name} is empty (shape {arr.shape})")
    return check_finite(_to_float(_rgb(arr, 3), dtype), name, finite, stacklevel=2)


def check_latlong(a, name: str = "probe", *, dtype=np.float32, finite: str = "raise",
                  two_to_one: bool = False) -> np.ndarray:
    """A lat-long probe ``(H, W, 3)`` (any ``W``; ``W = 2H`` with ``two_to_one``), checked once.

    The diffuse methods integrate any width (2:1 is usual); blends and conversions need 2:1
    (:func:`check_probe` with ``"latlong"``).  Arguments as :func:`check_image`.
    """
    arr = real_array(a, name)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or (two_to_one and arr.shape[1] != 2 * arr.shape[0]):
        want = "(H, 2H, 3)" if two_to_one else "(H, W, 3)"
        raise ShapeMismatchError(f"{name} must be a lat-long {want} array, got shape {arr.shape}")
    if arr.size == 0:
        raise InputError(f"{name} is empty (shape {arr.shape})")
    return check_finite(_to_float(_rgb(arr, 3), dtype), name, finite, stacklevel=2)


def check_layout(layout, allowed=PROBE_LAYOUTS, what: str = "probe layout", hint: str = "") -> str:
    """``layout`` if it is one of ``allowed``; InputError naming the choices otherwise."""
    if not isinstance(layout, str) or layout not in allowed:
        raise InputError(f"unknown {what} {layout!r}; use one of {', '.join(allowed)}{hint}")
    return layout


def probe_size(shape, layout: str, name: str = "probe") -> int:
    """The ``size`` of a probe of ``shape`` in ``layout`` (lat-long height, face side, disk side).

    The one shape rule of the probe layouts (:mod:`relightviewer.probe.convert`'s table); the
    last axis may be 3 or 4 (alpha).  Raises ShapeMismatchError for a shape that is not of
    ``layout``, InputError for an empty one or an unknown layout.
    """
    check_layout(layout)
    shape = tuple(int(s) for s in shape)
    if layout in ("cube", "faces"):
        ok = len(shape) == 4 and shape[0] == 6 and shape[1] == shape[2] and shape[3] in (3, 4)
        want, n = "a cube (6, N, N, 3) array", shape[1] if ok else 0
    else:
        ok = len(shape) == 3 and shape[2] in (3, 4)
        h, w = shape[:2] if ok else (0, 0)
        if layout == "latlong":
            ok, want, n = ok and w == 2 * h, "a lat-long (H, 2H, 3) array", h
        elif layout in DISK_LAYOUTS:
            ok, want, n = ok and w == h, f"a square {layout} (N, N, 3) image", h
        else:
            (rows, cols), _ = CUBE_FILE_LAYOUTS[layout]
            ok = ok and not (h % rows or w % cols or h // rows != w // cols)
            want, n = f"a {layout} image {cols}N wide and {rows}N high (square faces)", h // rows
    if not ok:
        raise ShapeMismatchError(f"{name} must be {want}, got shape {shape}")
    if n < 1:
        raise InputError(f"{name} is empty (shape {shape})")
    return int(n)


def check_probe(a, layout: str, name: str = "probe", *, dtype=np.float32, finite: str = "raise") -> np.ndarray:
    """A probe in ``layout``, checked once: shape (:func:`probe_size`), dtype, NaN/inf.

    Parameters
    ----------
    a : array_like
        The probe (a fourth channel is alpha and is dropped).
    layout : str
        One of :data:`PROBE_LAYOUTS`.
    name : str
        How messages name the input (``"probe 'park'"``, ``"probe B"``).
    dtype : np.float32 (default), np.float64 or None (keep float32/float64)
    finite : {"raise", "repair", "allow"}

    Returns
    -------
    ndarray
        ``(H, 2H, 3)``, ``(N, N, 3)``, ``(6, N, N, 3)`` or the cross / strip image.
    """
    arr = real_array(a, name)
    probe_size(arr.shape, layout, name)
    return check_finite(_to_float(_rgb(arr, arr.ndim), dtype), name, finite, stacklevel=2)


def check_cube(a, name: str = "probe", *, dtype=np.float32, finite: str = "raise") -> np.ndarray:
    """A GL cube map ``(6, N, N, 3)``: :func:`check_probe` with ``"cube"``."""
    arr = real_array(a, name)
    probe_size(arr.shape, "cube", name)
    return check_finite(_to_float(_rgb(arr, 4), dtype), name, finite, stacklevel=2)


def check_sh_coeffs(c, name: str = "SH coefficients", *, finite: str = "raise") -> np.ndarray:
    """SH coefficients ``((order + 1)², 3)`` as float64, checked once."""
    arr = real_array(c, name)
    k = arr.shape[0] if arr.ndim == 2 else 0
    if arr.ndim != 2 or arr.shape[1] != 3 or k < 1 or math.isqrt(k) ** 2 != k:
        raise ShapeMismatchError(f"{name} must have shape ((order + 1)², 3): 1, 4, 9, 16 ... rows, got {arr.shape}")
    return check_finite(arr.astype(np.float64, copy=False), name, finite, stacklevel=2)


def check_number(value, name: str, *, low: float | None = None, high: float | None = None, hint: str = "") -> float:
    """A finite real number (not a bool, not a string) within ``[low, high]``, as a float.

    ``hint`` is appended to the range in the message (``" (0 = probe A, 1 = probe B)"``).
    """
    if low is not None and high is not None:
        want = f"a number in [{low:g}, {high:g}]"
    elif low is not None:
        want = f"a number >= {low:g}"
    elif high is not None:
        want = f"a number <= {high:g}"
    else:
        want = "a finite number"
    bad = isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real)
    v = float("nan") if bad else float(value)
    if bad or not np.isfinite(v) or (low is not None and v < low) or (high is not None and v > high):
        raise InputError(f"{name} must be {want}{hint}, got {value!r}")
    return v


def check_weight(weight, name: str = "weight", hint: str = "") -> float:
    """A mixing weight: :func:`check_number` in ``[0, 1]``."""
    return check_number(weight, name, low=0.0, high=1.0, hint=hint)


def check_int(value, name: str, *, low: int | None = None, high: int | None = None) -> int:
    """An integer (Python or numpy, not a bool, not a float) within ``[low, high]``, as an int."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        ok = False
    else:
        ok = (low is None or value >= low) and (high is None or value <= high)
    if not ok:
        if low is not None and high is not None:
            want = f"an integer in {low}..{high}"
        elif low in (0, 1):
            want = "a positive integer" if low == 1 else "a non-negative integer"
        elif low is not None:
            want = f"an integer >= {low}"
        elif high is not None:
            want = f"an integer <= {high}"
        else:
            want = "an integer"
        raise InputError(f"{name} must be {want}, not {value!r}")
    return int(value)
