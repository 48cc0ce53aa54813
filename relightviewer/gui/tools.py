"""The Tools menu: the offline modules behind a form, run as background jobs.

Each :class:`Tool` names the offline function it calls (imported only when it runs, so a
module that is not installed/built yet makes its menu entry disabled with the reason instead
of breaking the viewer), the fields of its dialog, and what its result becomes in the scene:
a probe (added to the probe switch) or one slot of the wall texture set.

No GL or ImGui here; tools are tested without a window.
"""

from __future__ import annotations

import glob
import importlib
import importlib.util
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from relightviewer.errors import InputError

__all__ = ["Field", "Tool", "ToolResult", "TOOLS", "get_tool", "available_tools", "expand_paths"]


@dataclass
class Field:
    """One input of a tool's dialog.

    ``kind``: ``path`` (an existing file), ``paths`` (files: a glob pattern or names separated by
    ``;`` or spaces), ``output`` (a file to write, may be empty = do not save), ``choice``
    (one of ``choices``), ``float``, ``text`` (free text, may be empty).
    """

    name: str
    label: str
    kind: str
    default: Any = ""
    choices: tuple[str, ...] = ()
    help: str = ""
    required: bool = True
    #: optional check/convert of a non-empty ``text`` value (raises :class:`InputError`)
    validate: Callable[[str], Any] | None = None


@dataclass
class ToolResult:
    """What a tool produced: ``kind`` is ``probe`` or ``wall:<slot>``; ``image`` is
    ``(H, W, 3) float32``; ``saved`` the file written, if any."""

    kind: str
    name: str
    image: np.ndarray
    saved: Path | None = None
    #: a diffuse (irradiance) probe the scene should light with, for ``probe`` results
    diffuse: np.ndarray | None = None
    #: what to write to the output file when it is not ``image``
    save: np.ndarray | None = None
    #: the result before rectification, in the photos' frame (the reflectance tool), so the
    #: corner picker can rectify it again with other corners
    source: np.ndarray | None = None


@dataclass
class Tool:
    """A Tools-menu entry.

    ``module``/``function`` name the offline front door; ``call(fn, params, progress)`` adapts
    the dialog's parsed values to it and returns a :class:`ToolResult`.
    """

    key: str
    label: str
    module: str
    function: str
    fields: list[Field]
    call: Callable[[Callable, dict, Callable], ToolResult]
    description: str = ""
    alternatives: list[tuple[str, str]] = field(default_factory=list)

    def resolve(self) -> Callable:
        """The offline function; raises :class:`InputError` saying what is missing."""
        for module, function in [(self.module, self.function), *self.alternatives]:
            try:
                spec = importlib.util.find_spec(module)
            except ModuleNotFoundError:
                spec = None
            if spec is None:
                continue
            fn = getattr(importlib.import_module(module), function, None)
            if fn is not None:
                return fn
        raise InputError(
            f"{self.label}: not available in this build ({self.module}.{self.function} is missing)"
        )

    def availability(self) -> tuple[bool, str]:
        """``(available, reason)`` for the menu (reason empty when available)."""
        try:
            self.resolve()
        except InputError as exc:
            return False, str(exc)
        except ImportError as exc:  # the module exists but fails to import (a missing dependency)
            return False, f"{self.label}: {self.module} cannot be imported ({exc})"
        return True, ""

    def defaults(self) -> dict:
        return {f.name: f.default for f in self.fields}

    def parse(self, values: dict) -> dict:
        """Check and convert the dialog's values; raises :class:`InputError` naming the field."""
        out: dict[str, Any] = {}
        for f in self.fields:
            raw = values.get(f.name, f.default)
            text = str(raw).strip() if not isinstance(raw, bool) else raw
            if f.kind == "path":
                if not text:
                    if f.required:
                        raise InputError(f"{self.label}: {f.label} is required")
                    out[f.name] = None
                    continue
                p = Path(text).expanduser()
                if not p.is_file():
                    raise InputError(f"{self.label}: {f.label}: {p}: no such file")
                out[f.name] = p
            elif f.kind == "paths":
                files = expand_paths(text)
                if not files and f.required:
                    raise InputError(f"{self.label}: {f.label}: no files match {text!r}")
                out[f.name] = files
            elif f.kind == "output":
                out[f.name] = Path(text).expanduser() if text else None
                if out[f.name] is not None and not out[f.name].parent.exists():
                    raise InputError(f"{self.label}: {f.label}: folder {out[f.name].parent} does not exist")
            elif f.kind == "choice":
                if text not in f.choices:
                    raise InputError(f"{self.label}: {f.label} must be one of {', '.join(f.choices)}")
                out[f.name] = text
            elif f.kind == "float":
                try:
                    out[f.name] = float(text)
                except ValueError:
                    raise InputError(f"{self.label}: {f.label} must be a number, got {text!r}") from None
                if not np.isfinite(out[f.name]):
                    raise InputError(f"{self.label}: {f.label} must be finite")
            else:
                if f.required and not text:
                    raise InputError(f"{self.label}: {f.label} is required")
                if f.validate is not None and text:
                    try:
                        f.validate(text)
                    except InputError as exc:
                        raise InputError(f"{self.label}: {f.label}: {exc}") from None
                out[f.name] = text
        return out

    def run(self, params: dict, progress) -> ToolResult:
        """Run in a worker thread: resolve the function, call it, save the result if asked."""
        fn = self.resolve()
        result = self.call(fn, params, progress)
        image = np.asarray(result.image, dtype=np.float32)
        if image.ndim != 3 or image.shape[-1] != 3:
            raise InputError(f"{self.label}: produced an array of shape {image.shape}, not (H, W, 3)")
        if not np.isfinite(image).all():
            raise InputError(f"{self.label}: the result has non-finite values")
        result.image = image
        out = params.get("output")
        if out is not None:
            from relightviewer.imageio import check_outputs, write_image

            given = [params[f.name] for f in self.fields if f.kind in ("path", "paths")]
            inputs = [v for v in given if isinstance(v, Path)]
            inputs += [p for v in given if isinstance(v, list) for p in v]
            check_outputs([out], inputs)
            write_image(out, np.asarray(result.save if result.save is not None else image, dtype=np.float32))
            result.saved = out
        return result


def expand_paths(text: str) -> list[Path]:
    """Files from a glob pattern or a list separated by ``;`` (or whitespace), sorted per pattern."""
    text = text.strip()
    if not text:
        return []
    parts = [p for p in (text.split(";") if ";" in text else text.split()) if p.strip()]
    files: list[Path] = []
    for part in parts:
        part = str(Path(part.strip()).expanduser())
        if any(c in part for c in "*?["):
            files.extend(Path(p) for p in sorted(glob.glob(part)))
        else:
            p = Path(part)
            if not p.is_file():
                raise InputError(f"{p}: no such file")
            files.append(p)
    return files


def _accepts(fn: Callable, name: str) -> bool:
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def _with_progress(fn: Callable, progress, *args, **kwargs):
    """Call ``fn`` passing ``progress=`` when it takes one (every long offline function should)."""
    if _accepts(fn, "progress"):
        kwargs["progress"] = progress
    return fn(*args, **kwargs)


def _image_of(result) -> np.ndarray:
    """The (H, W, 3) image in an offline function's return value (an array, or an object or
    tuple holding one)."""
    if isinstance(result, np.ndarray):
        return result
    for attr in ("radiance", "image", "reflectance", "irradiance", "probe"):
        value = getattr(result, attr, None)
        if isinstance(value, np.ndarray):
            return value
    if isinstance(result, tuple | list):
        for item in result:
            if isinstance(item, np.ndarray) and item.ndim == 3:
                return item
    raise InputError(f"unexpected result type {type(result).__name__} (no image in it)")


LOAD_AS = ("probe", "wall:radiance", "wall:reflectance", "wall:texture")


# -- the tools -------------------------------------------------------------------------------


def _call_merge(fn, p, progress) -> ToolResult:
    from relightviewer.hdr.times import parse_time, times_for_files

    images = p["images"]
    if len(images) < 2:
        raise InputError("Merge exposures: give at least two bracketed photos")
    times = None  # None: the merge reads EXIF exposure times
    if p["times"]:
        list_file = Path(p["times"]).expanduser()
        if list_file.is_file():
            times = times_for_files(images, list_file)
        else:
            try:
                times = [parse_time(t) for t in p["times"].replace(",", " ").split()]
            except (ValueError, InputError):
                raise InputError(
                    f"Merge exposures: exposure times {p['times']!r}: not a list file or seconds like 1/250 1/60"
                ) from None
            if len(times) != len(images):
                raise InputError(f"Merge exposures: {len(images)} photos but {len(times)} exposure times")
    result = _with_progress(fn, progress, [str(f) for f in images], times, method=p["method"])
    return ToolResult(p["load_as"], images[0].stem + " (merged)", _image_of(result))


def _read_probe(path: Path, layout: str):
    from relightviewer.probe.io import read_probe

    return read_probe(path, None if layout == "auto" else layout)


def _latlong(image, layout: str, progress=None) -> np.ndarray:
    if layout == "latlong":
        return np.asarray(image, dtype=np.float32)
    from relightviewer.probe.convert import convert_probe

    return convert_probe(image, layout, "latlong", progress=progress)


def _call_stitch(fn, p, progress) -> ToolResult:
    from relightviewer.imageio import read_image

    image = read_image(p["image"])
    if p["encoding"] == "srgb":  # an LDR frame: decode to linear for a preview probe
        from relightviewer.intrinsic.linearize import srgb_to_linear

        image = srgb_to_linear(image)
    result = _with_progress(fn, progress, image, fov=p["fov"], model=p["lens"], refine=p["refine"] == "yes")
    return ToolResult("probe", p["image"].stem + " (stitched)", _image_of(result))


def _call_convert(fn, p, progress) -> ToolResult:
    image, layout = _read_probe(p["probe"], p["layout"])
    result = _with_progress(fn, progress, image, layout, "latlong")
    return ToolResult("probe", p["probe"].stem, _image_of(result))


def _call_diffuse(fn, p, progress) -> ToolResult:
    image, layout = _read_probe(p["probe"], "auto")
    latlong = _latlong(image, layout)
    result = _with_progress(fn, progress, latlong, p["method"], layout="latlong", size=64)
    irradiance = np.asarray(getattr(result, "map", result), dtype=np.float32)
    if p["load_as"] == "lighting":
        # the probe lights the scene through this diffuse probe (not the renderer's own SH fit)
        return ToolResult("probe", p["probe"].stem + f" (diffuse: {p['method']})", latlong, diffuse=irradiance,
                          save=irradiance)  # fmt: skip
    # Show the diffuse probe itself as radiance E/π: a white diffuse surface facing a direction
    # has exactly that radiance, so the map reads in the probe's own units.
    return ToolResult("probe", p["probe"].stem + " (E/pi)", irradiance / np.float32(np.pi), save=irradiance)


def _call_reflectance(fn, p, progress) -> ToolResult:
    """What ``relightviewer reflectance`` does: :func:`~relightviewer.intrinsic.load_sequence`
    (LDR codes linearised, black and clipped codes and the user mask excluded per sample), the
    estimator with ``mask=seq.mask`` and ``saturation=seq.saturation``, then the optional
    rectification of the reflectance map."""
    from relightviewer.intrinsic import load_sequence
    from relightviewer.intrinsic.linearize import parse_linearize
    from relightviewer.intrinsic.rectify import default_size, parse_corners, parse_size, rectify

    images = p["images"]
    if len(images) < 2:
        raise InputError("Compute reflectance map: give at least two photos of the wall under different light")
    corners = parse_corners(p["corners"]) if p.get("corners") else None
    if p.get("size") and corners is None:
        raise InputError("Compute reflectance map: the texture size needs the rectify corners too")
    size = parse_size(p["size"]) if p.get("size") else (default_size(corners) if corners is not None else None)
    seq = load_sequence(
        images,
        linearize=parse_linearize(p["linearize"] or "none"),
        mask=p.get("mask"),
        invert_mask=p.get("invert_mask") == "yes",
        progress=_span(progress, 0.0, 0.3),
    )
    result = _with_progress(
        fn, _span(progress, 0.3, 0.9 if corners is not None else 1.0), seq.images, seq.mask,
        method="weiss2001", normalize=p.get("normalize", "percentile"), albedo=float(p.get("albedo", 0.8)),
        saturation=seq.saturation, keep_images=False,
    )  # fmt: skip
    reflectance = np.asarray(_image_of(result), np.float32)
    image = reflectance
    if corners is not None:
        image = rectify(reflectance, corners, size, progress=_span(progress, 0.9, 1.0))
    kind = "HDR" if seq.kind == "hdr" else "LDR"
    return ToolResult("wall:reflectance", f"reflectance ({len(seq.images)} {kind} photos)", image, source=reflectance)


def _span(progress, lo: float, hi: float):
    """``progress`` mapped into ``[lo, hi]`` (a stage of a longer job)."""
    return lambda f, msg="": progress(lo + (hi - lo) * float(f), msg)


def _check_linearize(text: str) -> None:
    from relightviewer.intrinsic.linearize import parse_linearize

    parse_linearize(text)


def _check_corners(text: str) -> None:
    from relightviewer.intrinsic.rectify import parse_corners

    parse_corners(text)


def _check_size(text: str) -> None:
    from relightviewer.intrinsic.rectify import parse_size

    parse_size(text)


_OUT = Field("output", "save as (optional)", "output", "", required=False,
             help="also write the result to this file (.hdr or .exr); empty: only load it")  # fmt: skip
_LAYOUTS = ("auto", "latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "cube")

TOOLS: list[Tool] = [
    Tool(
        "merge", "Merge exposures", "relightviewer.hdr", "merge_exposures",
        [
            Field("images", "photos", "paths", "", help="bracketed LDR photos: a glob (stack/*.png) or a;b;c"),
            Field("times", "exposure times", "text", "", required=False,
                  help="a list file (name seconds per line), or seconds like 1/250 1/60 1/15; empty: EXIF"),
            Field("method", "method", "choice", "debevec1997", choices=("debevec1997", "robertson2003")),
            Field("load_as", "load result as", "choice", "probe", choices=LOAD_AS),
            _OUT,
        ],
        _call_merge,
        "Debevec & Malik 1997: recover the camera response and merge the stack into a radiance map.",
    ),
    Tool(
        "stitch", "Stitch fisheye", "relightviewer.probe.fisheye", "stitch_dual_fisheye",
        [
            Field("image", "dual-fisheye frame", "path", "",
                  help="FRONT circle left, BACK circle right (as 360 cameras write them); HDR or LDR"),
            Field("fov", "lens field of view (degrees)", "float", "194"),
            Field("lens", "lens model", "choice", "equidistant", choices=("equidistant", "equisolid")),
            Field("encoding", "pixel encoding", "choice", "linear", choices=("linear", "srgb"),
                  help="linear: an HDR frame (merge the exposures first); srgb: one LDR frame, a preview"),
            Field("refine", "refine the lens rotation on the seam", "choice", "yes", choices=("yes", "no"),
                  help="search the small rotation between the lenses that best matches the overlap (slower)"),
            _OUT,
        ],
        _call_stitch,
        "Stitch a dual-fisheye frame (two back-to-back 180°+ lenses) into a 360° lat-long probe.",
    ),
    Tool(
        "convert", "Convert probe", "relightviewer.probe.convert", "convert_probe",
        [
            Field("probe", "probe file", "path", ""),
            Field("layout", "its layout", "choice", "auto", choices=_LAYOUTS),
            _OUT,
        ],
        _call_convert,
        "Resample a probe of any layout (angular, mirror ball, crosses, strip) to lat-long and load it.",
    ),
    Tool(
        "diffuse", "Compute diffuse probe", "relightviewer.diffuse", "compute_irradiance",
        [
            Field("probe", "probe file", "path", ""),
            Field("method", "method", "choice", "sh", choices=("sh", "exact", "auto")),
            Field("load_as", "use it", "choice", "lighting", choices=("lighting", "show E/pi"),
                  help="lighting: the probe lights the model through this diffuse probe; "
                       "show E/pi: look at the diffuse probe as an environment"),
            _OUT,
        ],
        _call_diffuse,
        "Irradiance map of a probe: spherical harmonics (Ramamoorthi & Hanrahan 2001) or exact summation.",
    ),
    Tool(
        "reflectance", "Compute reflectance map", "relightviewer.intrinsic", "estimate_reflectance",
        [
            Field("images", "photos of the wall", "paths", "", help="the same view under changing light"),
            Field("linearize", "photo encoding (linearize)", "text", "srgb", required=False,
                  validate=_check_linearize,
                  help="LDR photos: srgb (camera JPEGs), none (codes/255), gamma:G, or a response curve "
                       ".csv from `relightviewer hdr response`; HDR inputs: none (they are linear). "
                       "Black and clipped codes are left out either way."),
            Field("mask", "mask image (optional)", "path", "", required=False,
                  help="white = use the pixel, black = ignore it (trees, passers-by)"),
            Field("invert_mask", "invert the mask", "choice", "no", choices=("no", "yes"),
                  help="yes: the mask marks the pixels to IGNORE"),
            Field("normalize", "scale rule", "choice", "percentile", choices=("percentile", "white", "input", "none"),
                  help="percentile: the 99th luminance percentile = albedo; white: per channel; "
                       "input: the photos' units; none: log R of zero mean"),
            Field("albedo", "albedo at the 99th percentile", "float", "0.8"),
            Field("corners", "rectify corners (optional)", "text", "", required=False, validate=_check_corners,
                  help="X1,Y1,...,X4,Y4: the wall's top-left, top-right, bottom-right, bottom-left corners "
                       "in the photo (pixels, origin top-left); Tools > Rectify wall photo picks them"),
            Field("size", "texture size WxH (optional)", "text", "", required=False, validate=_check_size,
                  help="size of the rectified texture; empty: the quadrilateral's mean edge lengths"),
            _OUT,
        ],
        _call_reflectance,
        "Weiss 2001: the reflectance map from photos through a day; replaces the wall's reflectance.",
    ),
]


def get_tool(key: str) -> Tool:
    for tool in TOOLS:
        if tool.key == key:
            return tool
    raise InputError(f"unknown tool {key!r}; tools: {', '.join(t.key for t in TOOLS)}")


def available_tools() -> dict[str, tuple[bool, str]]:
    """``{key: (available, reason)}`` for the Tools menu."""
    return {tool.key: tool.availability() for tool in TOOLS}
