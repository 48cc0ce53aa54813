"""The Tools menu: the offline tasks behind a form, run as background jobs.

Each :class:`Tool` is a dialog in front of one task of :mod:`relightviewer.tasks` (the same
pipeline the command line runs): its fields are parsed into the task's options, the task runs
in a worker thread, and its result becomes part of the scene: a probe (added to the probe
switch) or one slot of the wall texture set.  A tool also names the core function its task
needs; that module is imported only to check it, so a module that is missing or fails to import
makes the menu entry disabled with the reason instead of breaking the viewer.

Errors about an option (:class:`~relightviewer.errors.OptionError`) are worded with the
dialog's field labels, never with command-line flags.

No GL or ImGui here; tools are tested without a window.
"""

from __future__ import annotations

import glob
import importlib
import importlib.util
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from relightviewer.errors import InputError, OptionError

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
    #: optional parser of a non-empty ``text`` value into the task's typed value (raises
    #: :class:`InputError`); the parsed value replaces the text, an empty text becomes None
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
    #: the result before rectification, in the photos' frame (the reflectance tool), so the
    #: corner picker can rectify it again with other corners
    source: np.ndarray | None = None
    #: the camera response the merge recovered or used (:class:`relightviewer.hdr.ResponseCurve`),
    #: plotted in the Merge exposures dialog and the exposure diagnostics
    curve: Any = None


@dataclass
class Tool:
    """A Tools-menu entry.

    ``module``/``function`` name the core function the tool's task needs (checked by
    :meth:`availability`); ``options(params)`` builds the task's options from the parsed dialog
    values (so :meth:`parse` reports bad combinations before the job starts) and
    ``call(params, progress)`` runs the task and returns a :class:`ToolResult`.
    """

    key: str
    label: str
    module: str
    function: str
    fields: list[Field]
    call: Callable[[dict, Callable], ToolResult]
    description: str = ""
    alternatives: list[tuple[str, str]] = field(default_factory=list)
    options: Callable[[dict], Any] | None = None

    def resolve(self) -> Callable:
        """The core function; raises :class:`InputError` saying what is missing."""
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

    def field_labels(self) -> dict[str, str]:
        """``{field name: label}``: how this dialog names an option in a message."""
        return {f.name: f.label.removesuffix(" (optional)") for f in self.fields}

    def _option_message(self, exc: OptionError) -> InputError:
        return InputError(f"{self.label}: {exc.worded(self.field_labels())}")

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
                if f.validate is None:
                    out[f.name] = text
                    continue
                try:
                    out[f.name] = f.validate(text) if text else None
                except OptionError as exc:
                    raise self._option_message(exc) from None
                except InputError as exc:
                    raise InputError(f"{self.label}: {f.label}: {exc}") from None
        if self.options is not None:
            try:
                self.options(out)
            except OptionError as exc:
                raise self._option_message(exc) from None
            except InputError as exc:
                raise InputError(f"{self.label}: {exc}") from None
        return out

    def run(self, params: dict, progress) -> ToolResult:
        """Run in a worker thread: check the core module is there, run the task (which saves
        the result when the dialog named an output file)."""
        self.resolve()
        try:
            result = self.call(params, progress)
        except OptionError as exc:
            raise self._option_message(exc) from None
        image = np.asarray(result.image, dtype=np.float32)
        if image.ndim != 3 or image.shape[-1] != 3:
            raise InputError(f"{self.label}: produced an array of shape {image.shape}, not (H, W, 3)")
        if not np.isfinite(image).all():
            raise InputError(f"{self.label}: the result has non-finite values")
        result.image = image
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


LOAD_AS = ("probe", "wall:radiance", "wall:reflectance", "wall:texture")


# -- the tools: dialog values -> task options -> task -> what the scene loads --------------------


def _merge_options(p: dict):
    from relightviewer.tasks.merge import MergeOptions

    return MergeOptions(p["images"], times=p["times"], method=p["method"], output=p["output"], align=p["align"],
                        deghost=p["deghost"], ev_step=p["ev_step"], raw_wb=p["raw_wb"])  # fmt: skip


def _parse_stops(text: str) -> float:
    """A number of stops typed in a dialog (its range is the task's to check)."""
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{text!r} is not a number of stops") from None


def _call_merge(p, progress) -> ToolResult:
    from relightviewer.tasks.merge import run_merge

    result = run_merge(_merge_options(p), progress)
    return ToolResult(p["load_as"], p["images"][0].stem + " (merged)", result.radiance, saved=p["output"],
                      curve=result.merge.response)


def _stitch_options(p: dict):
    from relightviewer.tasks.stitch import StitchOptions

    srgb = p["encoding"] == "srgb"  # one LDR frame (a preview): decoded, clipped codes left out of the seam
    return StitchOptions(dual=(p["image"],), fov=p["fov"], lens=p["lens"], srgb=srgb, clip=0.98 if srgb else None,
                         refine=p["refine"] == "yes", output=p["output"])  # fmt: skip


def _call_stitch(p, progress) -> ToolResult:
    from relightviewer.tasks.stitch import run_stitch

    result = run_stitch(_stitch_options(p), progress)
    return ToolResult("probe", p["image"].stem + " (stitched)", result.image, saved=p["output"])


def _convert_options(p: dict):
    from relightviewer.tasks.convert import ConvertOptions

    return ConvertOptions(p["probe"], to="latlong", layout=None if p["layout"] == "auto" else p["layout"],
                          output=p["output"])  # fmt: skip


def _call_convert(p, progress) -> ToolResult:
    from relightviewer.tasks.convert import run_convert

    result = run_convert(_convert_options(p), progress)
    return ToolResult("probe", p["probe"].stem, result.image, saved=p["output"])


def _diffuse_options(p: dict):
    from relightviewer.tasks.diffuse import DiffuseOptions

    return DiffuseOptions(p["probe"], method=p["method"], size=64, output=p["output"])


def _call_diffuse(p, progress) -> ToolResult:
    from relightviewer.tasks.diffuse import run_diffuse

    result = run_diffuse(_diffuse_options(p), progress)
    stem, saved = p["probe"].stem, p["output"]
    method = p["method"]
    chosen = result.irradiance.method if result.irradiance is not None else None
    if method == "auto" and chosen:
        method = f"auto: {chosen}"  # what auto chose for this probe
    if p["load_as"] == "lighting":
        # the probe lights the scene through this diffuse probe (not the renderer's own SH fit)
        return ToolResult("probe", f"{stem} (diffuse: {method})", result.latlong, diffuse=result.map,
                          saved=saved)  # fmt: skip
    # Show the diffuse probe itself as radiance E/π: a white diffuse surface facing a direction
    # has exactly that radiance, so the map reads in the probe's own units.
    return ToolResult("probe", stem + " (E/pi)", result.map / np.float32(np.pi), saved=saved)


def _reflectance_options(p: dict):
    from relightviewer.tasks.reflectance import ReflectanceOptions

    return ReflectanceOptions(p["images"], linearize=p["linearize"], mask=p["mask"],
                              invert_mask=p["invert_mask"] == "yes", normalize=p["normalize"], albedo=p["albedo"],
                              corners=p["corners"], size=p["size"], output=p["output"])  # fmt: skip


def _call_reflectance(p, progress) -> ToolResult:
    """What ``relightviewer reflectance`` does (:func:`relightviewer.tasks.run_reflectance`): LDR
    codes linearised, black and clipped codes and the user mask excluded per sample, the Weiss
    estimate, then the optional rectification; the unrectified map is kept for the corner picker."""
    from relightviewer.tasks.reflectance import run_reflectance

    result = run_reflectance(_reflectance_options(p), progress)
    name = f"reflectance ({len(result.paths)} {result.kind.upper()} photos)"
    return ToolResult("wall:reflectance", name, result.reflectance, saved=p["output"], source=result.unrectified)


def _parse_times(text: str):
    from relightviewer.tasks.parsing import parse_times

    return parse_times(text)


def _parse_linearize(text: str):
    from relightviewer.tasks.parsing import parse_linearize

    return parse_linearize(text)


def _parse_corners(text: str):
    from relightviewer.tasks.parsing import parse_corners

    return parse_corners(text)


def _parse_size(text: str):
    from relightviewer.tasks.parsing import parse_size

    return parse_size(text)


_OUT = Field("output", "save as (optional)", "output", "", required=False,
             help="also write the result to this file (.hdr or .exr); empty: only load it")  # fmt: skip
_LAYOUTS = ("auto", "latlong", "angular", "mirrorball", "cross-h", "cross-v", "strip", "cube")

TOOLS: list[Tool] = [
    Tool(
        "merge", "Merge exposures", "relightviewer.hdr", "merge_exposures",
        [
            Field("images", "photos", "paths", "", help="bracketed LDR photos: a glob (stack/*.png) or a;b;c"),
            Field("times", "exposure times", "text", "", required=False, validate=_parse_times,
                  help="a list file (name seconds per line), or seconds like 1/250 1/60 1/15; empty: EXIF"),
            Field("method", "method", "choice", "debevec1997", choices=("debevec1997", "robertson2003")),
            Field("ev_step", "EV step (optional)", "text", "", required=False, validate=_parse_stops,
                  help="stops between the exposures, for photos without EXIF and no times (e.g. 2)"),
            Field("align", "align hand-held photos", "choice", "none", choices=("none", "translation", "homography"),
                  help="translation: Ward's bitmaps; homography: rotation and tilt too (RANSAC, ECC)"),
            Field("deghost", "deghost, stops (optional)", "text", "", required=False, validate=_parse_stops,
                  help="leave out exposures that differ from the middle one by more than this (e.g. 1): "
                       "people or leaves that moved; empty: off"),
            Field("raw_wb", "RAW white balance", "choice", "as-shot", choices=("as-shot", "daylight", "none"),
                  help="camera RAW brackets only (linear data, no response recovery)"),
            Field("load_as", "load result as", "choice", "probe", choices=LOAD_AS),
            _OUT,
        ],
        _call_merge,
        "Debevec & Malik 1997: recover the camera response and merge the stack into a radiance map.",
        options=_merge_options,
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
        options=_stitch_options,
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
        options=_convert_options,
    ),
    Tool(
        "diffuse", "Compute diffuse probe", "relightviewer.diffuse", "compute_irradiance",
        [
            Field("probe", "probe file", "path", ""),
            Field("method", "method", "choice", "auto", choices=("auto", "sh", "exact"),
                  help="auto (as the command line): SH when it is accurate enough for this probe, else the "
                       "exact sum on the smallest source that is; sh: 9 SH coefficients; exact: full sum"),
            Field("load_as", "use it", "choice", "lighting", choices=("lighting", "show E/pi"),
                  help="lighting: the probe lights the model through this diffuse probe; "
                       "show E/pi: look at the diffuse probe as an environment"),
            _OUT,
        ],
        _call_diffuse,
        "Irradiance map of a probe: spherical harmonics (Ramamoorthi & Hanrahan 2001) or exact summation.",
        options=_diffuse_options,
    ),
    Tool(
        "reflectance", "Compute reflectance map", "relightviewer.intrinsic", "estimate_reflectance",
        [
            Field("images", "photos of the wall", "paths", "", help="the same view under changing light"),
            Field("linearize", "photo encoding (linearize)", "text", "srgb", required=False,
                  validate=_parse_linearize,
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
            Field("corners", "rectify corners (optional)", "text", "", required=False, validate=_parse_corners,
                  help="X1,Y1,...,X4,Y4: the wall's top-left, top-right, bottom-right, bottom-left corners "
                       "in the photo (pixels, origin top-left); Tools > Rectify wall photo picks them"),
            Field("size", "texture size WxH (optional)", "text", "", required=False, validate=_parse_size,
                  help="size of the rectified texture; empty: the quadrilateral's mean edge lengths"),
            _OUT,
        ],
        _call_reflectance,
        "Weiss 2001: the reflectance map from photos through a day; replaces the wall's reflectance.",
        options=_reflectance_options,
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
