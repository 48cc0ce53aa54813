"""``relightviewer render``: offscreen (EGL) render of a scene to PNG and, optionally, EXR."""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import re
from pathlib import Path

from relightviewer.errors import InputError

HELP = "render the relit model offscreen to a PNG (and the linear HDR frame to EXR)"
DESCRIPTION = """\
Render the scene offscreen through EGL with the viewer's shaders: the probe as background, the
model lit by the probe's diffuse (SH irradiance) and reflected light, then tone mapped on the GPU
with the thesis's equation  LDR = clamp(255 * (H * 2^exposure)^(1/gamma), 0, 255)  (or another
tone mapper).  --hdr-out writes the linear frame before tone mapping (float32 EXR or .hdr).

Without --model the default scene is used (assets/default_scene/, or a procedural building while
`relightviewer assets build` has not run); --scene loads another scene.json folder.  A --model
without --probe is lit by the default scene's sky.  A probe in
any layout (lat-long, cube strip/cross, angular map, mirror ball) replaces the scene's probes;
its diffuse lighting is computed on the fly unless --diffuse gives a precomputed one.

Exposure: without --exposure it is chosen automatically from the first HDR frame with
Reinhard's key value (the log-average luminance, brightest 1 % and black pixels left out, is
mapped to 0.18 — a mid-grey card); the chosen value is printed.  --exposure E fixes it
(--exposure 0 is the frame as it is, the behaviour before automatic exposure).

Lighting: a probe's sun, where one is detected, is split off and lit as a directional light
(drawn back into the sky) and casts shadows through a shadow map (--no-sun-shadows: unshadowed,
about 10 % faster on a software GL).  The diffuse light of the rest is
order-2 spherical harmonics (SH9) where they are within 2 % (p90) of the exact irradiance, else
the exact irradiance cube map sampled per pixel; a --diffuse probe is used as it is.  -v prints
which, and the SH error against exact.

examples:
  relightviewer render -o shot.png
  relightviewer render -o shadows.png --probe-name "early morning"
  relightviewer render -o shot.png --hdr-out shot.exr --probe sky.hdr --exposure -2 --gamma 2.2
  relightviewer render -o house.png --model house.obj --texture house.png --camera 45,20,30
  relightviewer render -o house.png --model house.obj --ground --probe park.hdr -v
  relightviewer render -o walls.png --wall compare --shading thesis --tonemap aces --size 1920x1080
  relightviewer render -o dusk.png --probe-name "late afternoon" --camera=-40,10 --exposure -1.5
  relightviewer render -o h14.png --hour 14.5 --no-sun-shadows
  relightviewer render -o berlin.png --hour 15.25 --lat 52.52 --lon 13.40 --date 2026-06-21 --utc-offset +02:00
  relightviewer render -o hazy.png --blend noon overcast --weight 0.3
  relightviewer render -o spin/ --turntable 72 --camera 0,20 --size 640x360
  relightviewer render -o day/house_%04d.png --hour 8:16:0.25 --exposure -1
  relightviewer render -o haze/ --blend noon overcast --weight 0:1:0.1 --hdr-out haze/

Sequences: --turntable N orbits the camera 360 degrees about the up axis in N frames (from the
--camera azimuth, at its elevation and distance); --hour START:STOP:STEP and --weight
START:STOP:STEP (STOP included) step the time of day or the blend.  -o (and --hdr-out) is then a
pattern with one %d field (frames/house_%04d.png) or a folder (frames/ -> frame_0000.png,
created if missing).  The whole sequence is drawn in one GL context; every file name is checked
before the first frame, and a sequence never replaces existing frames unless --force.  Automatic
exposure meters the first frame and holds that exposure for the whole sequence.  (A single
frame replaces its -o file, as before.)

A negative azimuth needs the `=` form (--camera=-40,10) so it is not read as an option.
"""

__all__ = ["HELP", "DESCRIPTION", "KEY_VALUE", "add_arguments", "run"]

MODEL_HELP_MATERIALS = ("diffuse", "mirror", "glass", "glossy")

#: Reinhard's key value the automatic exposure maps the log-average luminance to.
KEY_VALUE = 0.18


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, e.g. 1280x720, got {text!r}") from exc
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise argparse.ArgumentTypeError(f"size must be between 1x1 and 16384x16384, got {text!r}")
    return w, h


def _camera(text: str) -> tuple[float, float, float | None]:
    parts = text.split(",")
    try:
        values = [float(v) for v in parts]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"camera must be AZIMUTH,ELEVATION[,DISTANCE] in degrees/metres, got {text!r}"
        ) from exc
    if len(values) not in (2, 3):
        raise argparse.ArgumentTypeError(f"camera must be AZIMUTH,ELEVATION[,DISTANCE], got {text!r}")
    if len(values) == 3 and values[2] <= 0:
        raise argparse.ArgumentTypeError(f"camera distance must be > 0, got {values[2]}")
    return values[0], values[1], values[2] if len(values) == 3 else None


#: ``--occlusion-levels`` by default: the refined occlusion (benchmarks/reference.md, "Refined
#: occlusion directions": the accuracy goal of issue 12 is met with it, not without; its one-off
#: precompute is cached per mesh)
OCCLUSION_LEVELS_DEFAULT = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from relightviewer.render.settings import SHADINGS, TONEMAPS, WALL_MODES

    parser.add_argument("-o", "--output", required=True,
                        help="tone-mapped image (.png, .jpg, .tif); for a sequence a pattern (frames/house_%%04d.png) "
                        "or a folder (frames/)")
    parser.add_argument("--hdr-out", help="linear HDR frame before tone mapping (.exr or .hdr; a pattern or folder "
                        "for a sequence)")
    parser.add_argument("--probe", type=Path, help="light probe file (any layout); default: the scene's")
    parser.add_argument("--probe-layout", help="layout of --probe when it cannot be detected (e.g. angular)")
    parser.add_argument("--probe-name", help="which of the scene's probes to use (e.g. noon)")
    parser.add_argument("--diffuse", type=Path, help="precomputed diffuse (irradiance) probe for --probe")
    parser.add_argument("--hour", metavar="H",
                        help="light with the scene's day of probes at hour H (the viewer's time-of-day slider; "
                        "the default scene has 8-16 h); START:STOP:STEP renders a day-lapse sequence")
    place = parser.add_argument_group("clock time at a place (with --hour: H is the clock time there, decimal hours; "
                                      "the probes are lit at its solar time and the sun put where NREL SPA says)")
    place.add_argument("--lat", type=float, metavar="DEG", help="latitude, degrees north (default 36.99)")
    place.add_argument("--lon", type=float, metavar="DEG", help="longitude, degrees east (default -122.06)")
    place.add_argument("--utc-offset", metavar="+HH:MM", help="the clock's UTC offset (default: the standard time "
                       "of the longitude's meridian)")
    place.add_argument("--date", metavar="YYYY-MM-DD", help="the day (default 2026-03-21, the default scene's)")
    place.add_argument("--north", type=float, metavar="DEG",
                       help="compass bearing of the probes' -Z axis (default 0: -Z is north)")
    parser.add_argument("--blend", nargs=2, metavar=("A", "B"),
                        help="light with (1 - W)*A + W*B of two of the scene's probes (the viewer's blend)")
    parser.add_argument("--weight", default="0.5", metavar="W",
                        help="weight of B in --blend, 0 ... 1 (default 0.5); START:STOP:STEP renders a sequence")
    parser.add_argument("--turntable", type=int, metavar="N",
                        help="render N frames orbiting the camera 360 degrees about the up axis (a sequence)")
    parser.add_argument("--force", action="store_true",
                        help="let a sequence replace frames that exist already")
    parser.add_argument("--scene", type=Path, help="scene folder or scene.json (default: the default scene)")
    parser.add_argument("--model", type=Path, help="a model file instead of the scene (OBJ, glTF/GLB, PLY ...)")
    parser.add_argument("--texture", type=Path, help="base texture for every part of --model")
    parser.add_argument("--material", choices=MODEL_HELP_MATERIALS,
                        help="force one material type on every part (default: each part's own)")
    parser.add_argument("--up", choices=("y", "z"), default="y", help="up axis of --model (default y)")
    parser.add_argument("--ground", action="store_true",
                        help="stand --model on a grey ground disc (albedo 0.5) lit by the same light: it catches "
                        "the model's shadow and occludes the lower sky")
    parser.add_argument("--size", type=_size, default=(1280, 720), metavar="WxH", help="image size (default 1280x720)")
    parser.add_argument("--exposure", type=float, default=None,
                        help="exposure in stops (default: automatic, Reinhard's key value 0.18; "
                        "0 = the frame unscaled)")
    parser.add_argument("--gamma", type=float, default=2.2, help="display gamma > 0 (default 2.2)")
    parser.add_argument("--tonemap", choices=TONEMAPS, default="gamma",
                        help="tone mapper; gamma = the thesis's clamp(255*(H*2^E)^(1/g)) (default); ev = false "
                        "colour, one colour per stop from mid-grey (black < -6, white > +6)")
    parser.add_argument("--camera", type=_camera, metavar="AZ,EL[,DIST]",
                        help="orbit camera: azimuth and elevation in degrees, distance in metres "
                        "(default 30,15 and a distance that frames the model)")
    parser.add_argument("--wall", choices=WALL_MODES, default="texture",
                        help="wall base texture: radiance map, reflectance map, hand-made texture, or thirds")
    parser.add_argument("--shading", choices=SHADINGS, default="physical",
                        help="physical (energy-conserving) or thesis (the thesis's additive mix)")
    parser.add_argument("--yaw", type=float, default=0.0, help="environment rotation about +Y, degrees")
    parser.add_argument("--sun-shadows", action=argparse.BooleanOptionalAction, default=None,
                        help="the probe's detected sun (always lit as a directional light) casts shadows "
                        "(default: on; --no-sun-shadows lights it unshadowed)")
    parser.add_argument("--no-background", action="store_true", help="black background instead of the probe")
    for name, text in (("background-strength", "linear factor on the background shown (default 1; not the light)"),
                       ("background-blur", "blur the background, 0 ... 1 (a roughness: the probe's glossy levels)"),
                       ("background-opacity", "alpha of the background pixels, 0 ... 1 (PNG/TIFF keep it; 0 cuts "
                        "the model out)"),
                       ("env-strength", "linear factor on the environment's light on the model (default 1; a "
                        "split-off sun is not scaled)")):  # RenderSettings.BACKGROUND_RANGES
        parser.add_argument(f"--{name}", type=float, default=0.0 if name == "background-blur" else 1.0, help=text)
    parser.add_argument("--no-occlusion", action="store_true",
                        help="do not let the model occlude its own environment light (skips the per-mesh "
                        "ray-cast precomputation)")
    parser.add_argument("--occlusion-levels", type=int, choices=(0, 2), default=None,
                        help="the occlusion's directions: 0 = 256 world cells (~13 deg; ~1-2 s per mesh); 2 = "
                        "refined to 4096 (~3 deg) near silhouettes, so a softbox under an eave is shadowed where "
                        "a path tracer shadows it (studio_small_03 / house1 p90 41 -> 9 %%; every "
                        "benchmarks/reference.md row within issue 12's goal) for ~4-6x the first precompute "
                        "(~5-10 s per mesh on a loaded 2-core box); both are cached per mesh on disk, so a second "
                        f"render pays nothing (default {OCCLUSION_LEVELS_DEFAULT}; the environment variable "
                        "RELIGHTVIEWER_OCCLUSION_LEVELS=0 changes it, for the viewer too)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="also print how the frame was lit: the sun light, the diffuse model (SH9, exact "
                        "irradiance cube or the given diffuse probe) and its error against exact irradiance")


def run(args) -> int:
    from relightviewer.lighting.occlusion import default_refine_levels

    levels = getattr(args, "occlusion_levels", None)
    if levels is not None and args.no_occlusion:
        raise InputError("--occlusion-levels sets how the occlusion is computed; --no-occlusion turns it off: give one")
    return _run(args, default_refine_levels() if levels is None else levels)


def _run(args, occlusion_levels: int) -> int:
    from relightviewer.imageio import check_outputs, write_image
    from relightviewer.imageio.atomic import make_output_folder
    from relightviewer.imageio.ldr import LDR_SUFFIXES
    from relightviewer.progress import ConsoleProgress, sub_range
    from relightviewer.render.headless import frame_camera, render_frames
    from relightviewer.render.settings import RenderSettings
    from relightviewer.scene import default_scene, load_model, load_scene

    if args.model is not None and args.scene is not None:
        raise InputError("give either --model or --scene, not both")
    if args.texture is not None and args.model is None:
        raise InputError(f"{args.texture}: --texture applies to --model")
    if args.ground and args.model is None:
        raise InputError("--ground applies to --model (the default scene has its own ground)")
    if args.diffuse is not None and args.probe is None:
        raise InputError(f"{args.diffuse}: --diffuse needs --probe")
    chosen = [flag for flag, on in (("--probe", args.probe is not None), ("--probe-name", args.probe_name is not None),
                                    ("--hour", args.hour is not None), ("--blend", args.blend is not None)) if on]
    if len(chosen) > 1:
        raise InputError(f"give one of --probe, --probe-name, --hour and --blend, not {' and '.join(chosen)}")
    hours = _series(args.hour, "--hour", "a finite number of hours") if args.hour is not None else None
    place = _place(args)
    if place is not None and hours is None:
        raise InputError("--lat, --lon, --utc-offset, --date and --north give the place of an --hour clock time; "
                         "add --hour")  # fmt: skip
    show = session_hour if place is None else functools.partial(show_clock, place=place)
    weights = _series(args.weight, "--weight", "a number") if args.blend is not None else None
    if weights is not None and not all(0.0 <= w <= 1.0 for w in weights):
        raise InputError(f"--weight must be between 0 and 1, got {args.weight}")
    if args.turntable is not None and not 1 <= args.turntable <= MAX_FRAMES:
        raise InputError(f"--turntable must be 1 ... {MAX_FRAMES} frames, got {args.turntable}")
    steps = [(flag, len(v)) for flag, v in (("--hour", hours), ("--weight", weights)) if v is not None and len(v) > 1]
    if args.turntable is not None and steps:
        raise InputError(f"--turntable and a {steps[0][0]} range are two sequences; render one at a time")
    count = args.turntable if args.turntable is not None else (steps[0][1] if steps else None)
    # every output, every frame's file name, checked before anything is loaded or drawn
    outputs, frame_names = _output_names(args, count, LDR_SUFFIXES)
    inputs = [args.probe, args.diffuse, args.scene, args.model, args.texture]
    check_outputs([p for pair in frame_names for p in pair], inputs, made_folder=outputs.folder)
    if outputs.pattern is not None:
        existing = [p for pair in frame_names for p in pair if p is not None and (p.exists() or p.is_symlink())]
        if existing and not args.force:
            more = f" and {len(existing) - 1} more" if len(existing) > 1 else ""
            verb = "exist" if more else "exists"
            raise InputError(f"{existing[0]}{more}: {verb} already; give --force to replace the frames, or another "
                             "-o pattern or folder")
    try:
        settings = RenderSettings(
            exposure=0.0 if args.exposure is None else args.exposure, gamma=args.gamma, tonemap=args.tonemap,
            shading=args.shading,
            wall_mode=args.wall, env_yaw=args.yaw, show_background=not args.no_background,
            material_override=args.material if args.model is None else None,
            sun_shadows=args.sun_shadows is not False, occlusion=not args.no_occlusion,
            background_strength=args.background_strength, background_blur=args.background_blur,
            background_opacity=args.background_opacity, env_strength=args.env_strength,
        ).validate()
    except ValueError as exc:
        raise InputError(str(exc).replace("background_", "--background-").replace("env_strength", "--env-strength")) \
            from exc
    if settings.background_opacity < 1 and args.output.suffix.lower() in (".jpg", ".jpeg"):
        raise InputError(f"{args.output}: JPEG has no alpha for --background-opacity; write .png or .tif")

    progress = ConsoleProgress("render", enabled=not args.quiet)
    progress(0.0, "loading the scene")
    if args.model is not None:
        scene = load_model(args.model, texture=args.texture, material=args.material, up=args.up)
        if args.ground:
            from relightviewer.scene.procedural import ground_disc

            scene.parts.append(ground_disc(scene))
    elif args.scene is not None:
        scene = load_scene(args.scene)
    else:
        scene = default_scene()
    sky_note = None
    if args.probe is None and not scene.probes:
        # a model without a probe is lit by the default scene's sky, as the viewer does
        sky = default_scene()
        if not sky.probes:
            raise InputError(f"{args.model or args.scene}: the scene has no probe; give one with --probe")
        scene.probes = list(sky.probes)
        if args.probe_name is None:
            settings = settings.copy(probe=sky.default_probe or sky.probes[0].name)
        sky_note = f"lit by the default scene's sky ({settings.probe or args.probe_name}; give another with --probe)"

    if args.probe_name is not None:
        if args.probe_name not in scene.probe_names():
            known = ", ".join(scene.probe_names()) or "none"
            raise InputError(f"the scene has no probe named {args.probe_name!r} (it has: {known})")
        settings = settings.copy(probe=args.probe_name)
    probe_options = {}
    if args.probe_layout:
        probe_options["layout"] = args.probe_layout
    if args.diffuse is not None:
        from relightviewer.probe.io import read_probe

        probe_options["diffuse"] = read_probe(args.diffuse)[0]
    az, el, dist = args.camera if args.camera else (30.0, 15.0, None)
    camera = frame_camera(scene, az, el, dist)
    width, height = args.size
    notes = [sky_note] if sky_note else []

    def light(session) -> None:  # --hour / --blend: the viewer's time of day and blend, set up once
        if hours is not None:
            day = session.prepare_time_of_day(scene)
            session.set_time_of_day(day)
            show(session, hours[0])
            start, end = day.day.start, day.day.end
            if place is not None:  # the day's range in clock time there
                start, end = round(place.clock_hour(start), 2), round(place.clock_hour(end), 2)
            if min(hours) < start or max(hours) > end:
                notes.append(f"hours outside the day's {start:g}-{end:g} h hold its first or last probe")
        elif args.blend is not None:
            session.set_blend(args.blend[0], args.blend[1], weights[0])

    frames = _frames(camera, count or 1, args.turntable, hours, args.blend, weights, show)
    details: dict = {}
    sequence = render_frames(
        scene, settings, width, height, frames, probe=args.probe,
        probe_name=args.probe.stem if args.probe else "probe", progress=sub_range(progress, 0.05, 0.98),
        auto_exposure=_auto_exposure if args.exposure is None else None, details=details,
        lighting=light if hours is not None or args.blend is not None else None, count=count or 1,
        occlusion_levels=occlusion_levels, **probe_options,
    )
    with contextlib.closing(sequence):
        for index, ldr, hdr in sequence:
            if index == 0 and outputs.folder is not None:
                make_output_folder(outputs.folder)  # checked above; removed again if the command fails
            ldr_path, hdr_path = frame_names[index]
            write_image(ldr_path, ldr)
            if hdr_path is not None:
                write_image(hdr_path, hdr)
    if args.exposure is None:
        held = ", metered on the first frame and held" if count else ""
        notes.append(f"auto exposure {details['exposure']:+.2f} stops (key value {KEY_VALUE}{held})")
    if args.sun_shadows is True and not details["lighting"].get("shadows", False):  # asked for
        notes.append("no sun detected in the probe: rendered without sun shadows")
    if count:
        wrote = f"wrote {count} frames {outputs.describe()}"
    else:
        wrote = f"wrote {args.output}" + (f" and {args.hdr_out}" if args.hdr_out else "")
    progress(1.0, wrote + "".join(f"; {n}" for n in notes))
    if args.verbose:
        print(f"lighting: {details['lighting']['description']}")
    return 0


#: The most frames one sequence may have.
MAX_FRAMES = 100_000

_FIELD = re.compile(r"%(0?\d*)d")


def _series(text: str, flag: str, what: str) -> list[float]:
    """One value (``"14.5"``) or ``START:STOP:STEP`` with STOP included (``"6:18:0.5"``) as a
    list of floats; InputError naming ``flag`` otherwise."""
    parts = str(text).split(":")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = None
    if values is None or len(values) not in (1, 3):
        raise InputError(f"{flag} must be {what} or START:STOP:STEP (e.g. 6:18:0.5), got {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{flag} must be {what}, got {text!r}")
    if len(values) == 1:
        return values
    start, stop, step = values
    if step == 0 or (stop - start) * step < 0:
        raise InputError(f"{flag} {text}: the step must be non-zero and go from START towards STOP")
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    if n > MAX_FRAMES:
        raise InputError(f"{flag} {text} makes {n} frames; at most {MAX_FRAMES}")
    return [round(start + k * step, 12) for k in range(n)]


class _Outputs:
    """Where a render's frames go: ``pattern`` (``str`` with one ``%d`` field, or ``None`` for a
    single frame), ``folder`` a folder the command creates, or ``None``."""

    def __init__(self, pattern, hdr_pattern, folder):
        self.pattern, self.hdr_pattern, self.folder = pattern, hdr_pattern, folder

    def describe(self) -> str:
        both = [p for p in (self.pattern, self.hdr_pattern) if p is not None]
        return " and ".join(both)


def _sequence_pattern(text: str, flag: str, default_suffix: str, count: int | None) -> tuple[str | None, Path | None]:
    """``(pattern, folder to create)`` for a sequence output ``text`` (a ``%d`` pattern, or a
    folder, ending in ``/`` or existing: ``frame_%04d`` + ``default_suffix``); ``(None, None)``
    for a plain file name of a single frame."""
    path = Path(text)
    folder_form = text.endswith(("/", "\\")) or path.is_dir()
    fields = _FIELD.findall(text.replace("%%", ""))
    if count is None:
        if fields:
            raise InputError(f"{path}: {flag} is a frame-number pattern, but one frame is rendered; give --turntable N "
                             "or an --hour/--weight range (START:STOP:STEP)")  # fmt: skip
        return None, None
    if folder_form:
        return str(path).replace("%", "%%") + f"/frame_%04d{default_suffix}", (None if path.is_dir() else path)
    if len(fields) != 1 or "%" in _FIELD.sub("", text.replace("%%", "")):
        raise InputError(f"{path}: a sequence of {count} frames needs {flag} as a folder (frames/) or a pattern with "
                         "one frame number, e.g. frames/house_%04d.png")  # fmt: skip
    parent = path.parent
    return text, (parent if str(parent) and not parent.exists() else None)


def _output_names(args, count, ldr_suffixes):
    """Check -o/--hdr-out and list each frame's ``(ldr path, hdr path or None)``."""
    args.output_text, args.hdr_out_text = args.output, args.hdr_out
    args.output = Path(args.output)
    args.hdr_out = None if args.hdr_out is None else Path(args.hdr_out)
    pattern, folder = _sequence_pattern(args.output_text, "-o", ".png", count)
    hdr_pattern, hdr_folder = (None, None)
    if args.hdr_out is not None:
        hdr_pattern, hdr_folder = _sequence_pattern(args.hdr_out_text, "--hdr-out", ".exr", count)
    if Path(pattern or args.output).suffix.lower() not in ldr_suffixes:
        raise InputError(f"{args.output}: the tone-mapped output must be .png, .jpg or .tif (use --hdr-out for EXR)")
    if args.hdr_out is not None and Path(hdr_pattern or args.hdr_out).suffix.lower() not in (".exr", ".hdr", ".pic"):
        raise InputError(f"{args.hdr_out}: --hdr-out must be .exr or .hdr")
    if folder is not None and hdr_folder is not None and folder != hdr_folder:
        raise InputError(f"{args.hdr_out}: -o and --hdr-out would create two folders ({folder}, {hdr_folder}); "
                         "create one of them first")  # fmt: skip
    outputs = _Outputs(pattern, hdr_pattern, folder if folder is not None else hdr_folder)
    if count is None:
        if args.hdr_out is not None and args.hdr_out.resolve() == args.output.resolve():
            raise InputError(f"{args.output}: -o and --hdr-out name the same file")
        return outputs, [(args.output, args.hdr_out)]
    names = [(Path(pattern % k), Path(hdr_pattern % k) if hdr_pattern else None) for k in range(count)]
    return outputs, names


def session_hour(session, hour):
    """The viewer's time-of-day slider at ``hour`` (local solar time)."""
    return session.set_hour(hour)


def show_clock(session, hour, *, place):
    """The viewer's slider by clock time ``hour`` at ``place`` (:mod:`relightviewer.lighting.clock`)."""
    from relightviewer.lighting.clock import state_at_clock

    return session.set_state(state_at_clock(session.day, place, hour)[0])


def _place(args):
    """The :class:`~relightviewer.lighting.clock.Place` of the place options, or None without any."""
    given = {k: v for k, v in (("latitude", args.lat), ("longitude", args.lon), ("date", args.date),
                               ("north", args.north)) if v is not None}  # fmt: skip
    if args.utc_offset is not None:
        from relightviewer.synth.solar import parse_offset

        given["utc_offset"] = parse_offset(args.utc_offset).utcoffset(None).total_seconds() / 3600.0
    if not given:
        return None
    from relightviewer.lighting.clock import DEFAULT_PLACE

    if "longitude" in given and "utc_offset" not in given:
        given["utc_offset"] = None  # the new meridian's standard time
    return DEFAULT_PLACE.replace(**given)


def _frames(camera, count, turntable, hours, blend, weights, show=session_hour):
    """``(camera, light)`` per frame (:func:`relightviewer.render.headless.render_frames`)."""
    import dataclasses

    for k in range(count):
        cam = camera
        if turntable is not None:
            cam = dataclasses.replace(camera, azimuth=camera.azimuth + 360.0 * k / turntable)
        if hours is not None and len(hours) > 1:
            yield cam, (lambda session, h=hours[k]: show(session, h))
        elif blend is not None and len(weights) > 1:
            yield cam, (lambda session, w=weights[k]: session.set_blend(blend[0], blend[1], w))
        else:
            yield cam, None


def _auto_exposure(hdr):
    """Stops that map the frame's log-average luminance to :data:`KEY_VALUE` (``None`` for a
    black frame: the exposure then stays 0)."""
    from relightviewer.exposure import key_value_exposure

    found = key_value_exposure(hdr, key=KEY_VALUE)
    return None if found is None else found.exposure
