"""Build the embedded default scene (``assets/default_scene/``) from nothing but this code.

:func:`build_assets` writes, into one folder:

* the building: ``walls.obj`` / ``windows.obj`` (long facades, south and north),
  ``end_walls.obj`` / ``end_windows.obj`` (east and west), ``roof.obj``, ``ground.obj``
  (:mod:`relightviewer.synth.building`);
* the hand-made wall textures ``wall_texture.png`` / ``end_wall_texture.png``, ``roof.png``
  and the aerial-photo-like ``ground.png`` (:mod:`relightviewer.synth.textures`);
* sky probes ``sky_HHMM.hdr`` for the clear day and ``sky_overcast.hdr``, 512×256 lat-long
  (:mod:`relightviewer.synth.sky`);
* for both facade types, the wall through a day (:mod:`relightviewer.synth.wallday`) run
  through the project's own pipeline: a bracketed exposure set of the wall at
  :attr:`BuildConfig.bracket_hour` merged by :func:`relightviewer.hdr.merge_exposures`
  (Debevec & Malik 1997, response recovered from the bracket) into ``*_radiance.hdr``, and
  the day's images turned into ``*_reflectance.exr`` by
  :func:`relightviewer.intrinsic.estimate_reflectance` (Weiss 2001);
* ``scene.json`` (docs/scene_format.md) and ``build_report.json`` with the end-to-end errors of
  both chains against the known truth (the albedo the walls were rendered with, the radiance
  they were rendered to).

Everything is deterministic (fixed seeds, no clocks in the outputs): a rebuild reproduces the
committed files (bit for bit on the same platform; within float rounding elsewhere).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError, OutputError
from relightviewer.progress import ProgressFn, report
from relightviewer.synth import BUILD_STEPS
from relightviewer.synth.building import BuildingSpec, building_meshes, facades, write_obj
from relightviewer.synth.sky import (
    DEFAULT_DAY,
    DEFAULT_LATITUDE,
    DEFAULT_TURBIDITY,
    CIEOvercastSky,
    PreethamSky,
    SkyModel,
    render_latlong,
    snap_to_latlong,
    solar_direction,
)
from relightviewer.synth.textures import (
    ground_texture,
    handmade_wall_texture,
    roof_texture,
    site_trees,
    srgb_encode,
)
from relightviewer.synth.wallday import WallRenderer

__all__ = [
    "BuildConfig",
    "STEPS",
    "build_assets",
    "compare_assets",
    "step_files",
    "sky_model",
    "scene_document",
    "reflectance_errors",
]

#: Build steps in order; :func:`build_assets` can run a subset (``steps=``).
STEPS = BUILD_STEPS


@dataclass(frozen=True)
class BuildConfig:
    """Everything that decides the generated files."""

    spec: BuildingSpec = field(default_factory=BuildingSpec)
    probe_height: int = 256
    probe_hours: tuple = (8.0, 10.0, 12.0, 14.0, 16.0)
    default_probe: str = "noon"
    day_hours: tuple = (8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0)
    day_overcast: bool = True
    bracket_hour: float = 10.0
    bracket_exposures: int = 7
    bracket_stops: float = 2.0
    bracket_curve: str = "gamma"
    bracket_seed: int = 2001
    pixel_size: float = 0.05
    ground_size_px: int = 512
    roof_pixel_size: float = 0.1
    turbidity: float = DEFAULT_TURBIDITY
    latitude: float = DEFAULT_LATITUDE
    day_of_year: int = DEFAULT_DAY
    reflectance_albedo: float = 0.8  # estimate_reflectance's default normalisation target
    tree_shadows: bool = True  # the site's trees cast sun shadows on the walls

    def probe_name(self, hour: float) -> str:
        names = {8.0: "early morning", 10.0: "morning", 12.0: "noon", 14.0: "afternoon", 16.0: "late afternoon"}
        return names.get(float(hour), f"{hour:05.2f} h")


def _hhmm(hour: float) -> str:
    h = int(hour)
    m = int(round((hour - h) * 60))
    return f"{h:02d}{m:02d}"


def sky_model(config: BuildConfig, hour: float | None) -> SkyModel:
    """The clear sky at ``hour`` (solar time), or the overcast sky (``hour=None``).

    The sun is centred on its 512×256 probe pixel (:func:`snap_to_latlong`), and the wall
    renders use the same sun, so probe and shadows agree.
    """
    if hour is None:
        noon = solar_direction(12.0, config.day_of_year, config.latitude)
        return CIEOvercastSky(solar_altitude_deg=float(np.rad2deg(np.arcsin(noon[1]))))
    sun = snap_to_latlong(solar_direction(hour, config.day_of_year, config.latitude), config.probe_height)
    return PreethamSky(sun=sun, turbidity=config.turbidity, day_of_year=config.day_of_year)


def _write_png(path: Path, linear: np.ndarray) -> None:
    from relightviewer.imageio import write_image

    write_image(path, srgb_encode(linear).astype(np.float32))


def reflectance_errors(true: np.ndarray, estimate: np.ndarray, regions: dict | None = None) -> dict:
    """End-to-end errors of a reflectance estimate against the true albedo.

    ``lmse``: Grosse et al. (2009) local scale-invariant error (20-px windows);
    ``relative_rms`` / ``relative_median`` / ``relative_p95``: ``|α·est − true| / true`` after
    the one global scale ``α`` per channel (the median ratio) that the estimate cannot know;
    ``scale``: those α (how far the normalisation rule was from the truth).  ``regions`` maps
    names to ``(H, W) bool`` masks; each gets the relative errors over its pixels (same α).
    """
    from relightviewer.intrinsic import lmse

    t = np.asarray(true, np.float64)
    e = np.asarray(estimate, np.float64)
    log_ratio = np.log(t) - np.log(np.maximum(e, 1e-12))
    alpha = np.exp(np.median(log_ratio.reshape(-1, t.shape[-1]), axis=0))
    rel = np.abs(alpha * e - t) / t

    def stats(r: np.ndarray) -> dict:
        return {
            "relative_rms": float(np.sqrt(np.mean(r**2))),
            "relative_median": float(np.median(r)),
            "relative_p95": float(np.percentile(r, 95)),
        }

    out = {"lmse": float(lmse(t, e)), **stats(rel), "scale": [float(a) for a in alpha]}
    for name, mask in (regions or {}).items():
        m = np.asarray(mask, bool)
        if m.any():
            out[name] = {"fraction": float(m.mean()), **stats(rel[m])}
    return out


def _round(obj, digits: int = 6):
    if isinstance(obj, float):
        return float(f"{obj:.{digits}g}")
    if isinstance(obj, dict):
        return {k: _round(v, digits) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_round(v, digits) for v in obj]
    return obj


def scene_document(config: BuildConfig) -> dict:
    """The ``scene.json`` content (docs/scene_format.md, version 1)."""
    probes = [
        {"name": config.probe_name(h), "file": f"sky_{_hhmm(h)}.hdr", "time": float(h)} for h in config.probe_hours
    ]
    probes.append({"name": "overcast", "file": "sky_overcast.hdr"})
    return {
        "version": 1,
        "name": "College 8 (procedural)",
        "units": "m",
        "parts": [
            {"name": "walls", "mesh": "walls.obj", "texture_set": "wall", "material": "painted"},
            {"name": "windows", "mesh": "windows.obj", "texture_set": "wall", "material": "glass"},
            {"name": "end_walls", "mesh": "end_walls.obj", "texture_set": "end_wall", "material": "painted"},
            {"name": "end_windows", "mesh": "end_windows.obj", "texture_set": "end_wall", "material": "glass"},
            {"name": "roof", "mesh": "roof.obj", "texture": "roof.png", "material": "painted"},
            {"name": "ground", "mesh": "ground.obj", "texture": "ground.png", "material": "painted"},
        ],
        "texture_sets": {
            "wall": {"radiance": "wall_radiance.hdr", "reflectance": "wall_reflectance.exr",
                     "texture": "wall_texture.png"},
            "end_wall": {"radiance": "end_wall_radiance.hdr", "reflectance": "end_wall_reflectance.exr",
                         "texture": "end_wall_texture.png"},
        },
        "materials": {
            "painted": {"type": "diffuse", "albedo": [1.0, 1.0, 1.0]},
            "glass": {"type": "glass", "ior": 1.5, "tint": [0.6, 0.7, 0.7]},
        },
        "probes": probes,
        "default_probe": config.default_probe,
    }


def _wall_chain(config: BuildConfig, facade, out: Path, inputs: Path | None, progress) -> dict:
    """Day render → Weiss reflectance; bracket → Debevec merge; returns the error report."""
    from relightviewer.hdr import merge_exposures
    from relightviewer.hdr.synthetic import bracket_times, make_stack
    from relightviewer.imageio import write_image
    from relightviewer.intrinsic import estimate_reflectance

    name = facade.layout.texture_set
    trees = site_trees(config.spec) if config.tree_shadows else None
    renderer = WallRenderer(facade, config.spec, config.pixel_size, trees=trees,
                            progress=None if progress is None else (lambda f, m: progress(0.3 * f, m)))
    hours = list(config.day_hours) + ([None] if config.day_overcast else [])
    images = []
    for k, hour in enumerate(hours):
        images.append(renderer.render(sky_model(config, hour)))
        report(progress, 0.3 + 0.4 * (k + 1) / len(hours), f"{facade.name} wall: day image {k + 1}/{len(hours)}")
        if inputs is not None:
            label = "overcast" if hour is None else _hhmm(hour)
            write_image(inputs / f"{name}_day_{label}.hdr", images[-1])
    result = estimate_reflectance(images, albedo=config.reflectance_albedo, keep_images=False)
    reflectance = result.reflectance.astype(np.float32)
    write_image(out / f"{name}_reflectance.exr", reflectance, half=True)
    regions = {"wall_plane": renderer.height == 0, "recesses": renderer.height < 0, "sills": renderer.height > 0}
    errors = {"reflectance": reflectance_errors(renderer.albedo, reflectance, regions)}
    report(progress, 0.85, f"{facade.name} wall: bracket and merge")

    truth = renderer.render(sky_model(config, config.bracket_hour)).astype(np.float64)
    times = bracket_times(truth, config.bracket_exposures, stops=config.bracket_stops)
    stack = make_stack(truth, times, curve=config.bracket_curve, seed=config.bracket_seed)
    merged = merge_exposures(stack.codes, stack.times)
    radiance = merged.radiance.astype(np.float64)
    # The merge is relative (Debevec's g(Z_mid) = 0); one scale, as a luminance-meter reading of the
    # wall would give, puts it back into the probes' unit (10^4 cd/m^2) so that both agree.
    scale = float(np.median(truth[..., 1]) / np.median(radiance[..., 1]))
    radiance *= scale
    write_image(out / f"{name}_radiance.hdr", radiance.astype(np.float32))
    rel = np.abs(radiance - truth) / np.maximum(truth, 1e-12)
    errors["radiance"] = {
        "bracket_times_s": [float(t) for t in times],
        "calibration_scale": scale,
        "relative_rms": float(np.sqrt(np.mean(rel**2))),
        "relative_median": float(np.median(rel)),
        "relative_p95": float(np.percentile(rel, 95)),
        "saturated_pixels": int(merged.saturated),
        "black_pixels": int(merged.black),
    }
    if inputs is not None:
        from relightviewer.hdr.synthetic import write_stack

        folder = inputs / f"{name}_bracket_{_hhmm(config.bracket_hour)}"
        folder.mkdir(exist_ok=True)
        write_stack(folder, stack)
        write_image(inputs / f"{name}_radiance_truth.hdr", truth.astype(np.float32))
        write_image(inputs / f"{name}_albedo_truth.exr", renderer.albedo)
    errors["day_hours"] = ["overcast" if h is None else float(h) for h in hours]
    errors["image_size"] = list(renderer.shape)
    return errors


def build_assets(
    out_dir,
    progress: ProgressFn | None = None,
    *,
    config: BuildConfig | None = None,
    steps=STEPS,
    keep_inputs: bool = False,
) -> dict:
    """Generate the default scene into ``out_dir`` (created if missing); returns the build report.

    Parameters
    ----------
    out_dir : path-like
        Destination folder.  Existing files of the same names are replaced (atomically).
    progress : callable, optional
        ``progress(fraction, message)``.
    config : BuildConfig, optional
        Defaults reproduce the committed ``assets/default_scene``.
    steps : iterable of str
        A subset of :data:`STEPS` (tests build the cheap ones only).
    keep_inputs : bool
        Also write the intermediate inputs into ``out_dir/inputs/``: the day's HDR wall images,
        the bracketed PNG exposures with ``image_list.txt``, the true radiance and albedo.

    Returns
    -------
    dict
        The content of ``build_report.json`` (written by the ``"walls"`` step).
    """
    config = config or BuildConfig()
    steps = tuple(steps)
    unknown = set(steps) - set(STEPS)
    if unknown:
        raise InputError(f"unknown build step(s) {sorted(unknown)}; choose from {', '.join(STEPS)}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the folder ({exc.strerror or exc})") from exc
    inputs = None
    if keep_inputs:
        inputs = out / "inputs"
        inputs.mkdir(exist_ok=True)
    spec = config.spec
    weights = {"meshes": 0.03, "textures": 0.07, "probes": 0.1, "walls": 0.79, "scene": 0.01}
    done = 0.0

    def sub(step: str):
        base, span = done, weights[step]
        if progress is None:
            return None
        return lambda f, m: progress(base + span * f, m)

    report_doc: dict = {}
    from relightviewer.imageio import write_image
    from relightviewer.synth.building import facade_layout

    if "meshes" in steps:
        report(progress, done, "meshes")
        for name, mesh in building_meshes(spec).items():
            write_obj(out / f"{name}.obj", mesh, name)
    done += weights["meshes"]
    if "textures" in steps:
        report(progress, done, "textures")
        _write_png(out / "wall_texture.png",
                   handmade_wall_texture(facade_layout("long", spec), spec, config.pixel_size))
        _write_png(out / "end_wall_texture.png",
                   handmade_wall_texture(facade_layout("end", spec), spec, config.pixel_size))
        _write_png(out / "roof.png", roof_texture(spec, config.roof_pixel_size))
        _write_png(out / "ground.png", ground_texture(spec, config.ground_size_px))
    done += weights["textures"]
    if "probes" in steps:
        hours = list(config.probe_hours) + [None]
        for k, hour in enumerate(hours):
            report(progress, done + weights["probes"] * k / len(hours), "sky probes")
            probe = render_latlong(sky_model(config, hour), config.probe_height)
            label = "overcast" if hour is None else _hhmm(hour)
            write_image(out / f"sky_{label}.hdr", probe)
    done += weights["probes"]
    if "walls" in steps:
        walls = {}
        chosen = {f.layout.texture_set: f for f in facades(spec) if f.name in ("south", "east")}
        for k, (tset, facade) in enumerate(sorted(chosen.items(), key=lambda kv: kv[0] != "wall")):
            base, span = done + weights["walls"] * k / 2, weights["walls"] / 2
            cb = None if progress is None else (lambda f, m, b=base, s=span: progress(b + s * f, m))
            walls[tset] = {"facade": facade.name, **_wall_chain(config, facade, out, inputs, cb)}
        report_doc = {
            "note": "End-to-end errors of the default scene's wall textures against the truth they were "
                    "rendered from; written by `relightviewer assets build`.",
            "config": {k: v for k, v in asdict(config).items() if k != "spec"},
            "walls": walls,
        }
        from relightviewer.imageio import atomic_write_bytes

        atomic_write_bytes(out / "build_report.json",
                           (json.dumps(_round(report_doc), indent=2) + "\n").encode("utf-8"))
    done += weights["walls"]
    if "scene" in steps:
        from relightviewer.imageio import atomic_write_bytes

        text = json.dumps(scene_document(config), indent=2) + "\n"
        atomic_write_bytes(out / "scene.json", text.encode("utf-8"))
    report(progress, 1.0, "done")
    return report_doc


def _obj_numbers(path: Path) -> np.ndarray:
    values = []
    for line in path.read_text(encoding="ascii").splitlines():
        if line[:2] in ("v ", "vt", "vn"):
            values.extend(float(x) for x in line.split()[1:])
    return np.asarray(values)


def _close_json(a, b, rtol: float) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close_json(a[k], b[k], rtol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close_json(x, y, rtol) for x, y in zip(a, b))
    if isinstance(a, int | float) and isinstance(b, int | float) and not isinstance(a, bool):
        return bool(np.isclose(a, b, rtol=rtol, atol=1e-9))
    return a == b


def compare_assets(reference, candidate, names=None, *, rtol: float = 1e-3) -> list[str]:
    """Differences between two built asset folders; an empty list means they agree.

    Files are compared by content, with float tolerance: images by decoded pixels
    (``|a − b| ≤ rtol·|a| + one RGBE mantissa step``; PNGs within one 8-bit code; at most 0.1 %
    of the pixels may differ), OBJ files by their numbers (1e-5 m), JSON by value
    (numbers to ``rtol``; ``build_report.json`` to 5 %: its errors are statistics over
    thousands of pixels).  ``names`` restricts the comparison (default: every file of
    ``reference`` except ``inputs/``).
    """
    from relightviewer.imageio import read_image

    reference, candidate = Path(reference), Path(candidate)
    if names is None:
        names = sorted(p.name for p in reference.iterdir() if p.is_file())
    problems = []
    for name in names:
        a, b = reference / name, candidate / name
        if not a.exists() or not b.exists():
            problems.append(f"{name}: missing in {reference if not a.exists() else candidate}")
            continue
        if a.read_bytes() == b.read_bytes():
            continue
        suffix = a.suffix.lower()
        if suffix in (".hdr", ".exr", ".png"):
            x, y = read_image(a).astype(np.float64), read_image(b).astype(np.float64)
            if x.shape != y.shape:
                problems.append(f"{name}: shape {x.shape} vs {y.shape}")
                continue
            if suffix == ".png":
                bad = np.abs(x - y) > 1.5 / 255.0  # more than one 8-bit code
            else:
                # rtol plus one RGBE mantissa step (2^-7 of the pixel's largest channel; EXR halves
                # are finer).
                peak = np.abs(x).max(axis=-1, keepdims=True)
                bad = np.abs(x - y) > rtol * np.abs(x) + 2.0**-7 * peak
            if np.mean(bad) > 1e-3:
                problems.append(f"{name}: {100 * np.mean(bad):.2f} % of the pixels differ")
        elif suffix == ".obj":
            x, y = _obj_numbers(a), _obj_numbers(b)
            if x.shape != y.shape or not np.allclose(x, y, atol=1e-5):
                problems.append(f"{name}: geometry differs")
        elif suffix == ".json":
            tol = 0.05 if name == "build_report.json" else rtol
            if not _close_json(json.loads(a.read_text()), json.loads(b.read_text()), tol):
                problems.append(f"{name}: content differs")
        else:
            problems.append(f"{name}: bytes differ")
    return problems


def step_files(config: BuildConfig | None = None, steps=STEPS) -> list[str]:
    """Names of the files the given build steps write (without ``inputs/``)."""
    config = config or BuildConfig()
    names = {
        "meshes": [f"{n}.obj" for n in ("walls", "windows", "end_walls", "end_windows", "roof", "ground")],
        "textures": ["wall_texture.png", "end_wall_texture.png", "roof.png", "ground.png"],
        "probes": [f"sky_{_hhmm(h)}.hdr" for h in config.probe_hours] + ["sky_overcast.hdr"],
        "walls": [f"{t}_{k}" for t in ("wall", "end_wall") for k in ("radiance.hdr", "reflectance.exr")]
        + ["build_report.json"],
        "scene": ["scene.json"],
    }
    return [n for s in steps for n in names[s]]
