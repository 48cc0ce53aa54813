"""``relightviewer view``: open the relighting viewer window (the default command)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run", "parse_size"]

HELP = "open the viewer window: the model relit by a light probe, with an ImGui panel"
DESCRIPTION = """\
Open the relighting viewer: the model (the embedded default scene unless --model is given)
lit by a light probe, drawn with GLSL, tone-mapped on the GPU with the thesis's equation
LDR = clamp(N*(H*2^exposure)^(1/gamma), 0, N).

In the window:
  left-drag            orbit the camera          right- or middle-drag   pan
  mouse wheel          zoom                      R                       reset the camera
  1 / 2 / 3            camera preset: front / side / top
  H                    show / hide the list of every shortcut
  F12                  screenshot (PNG; EXR of the linear HDR frame if ticked in the panel)
  Esc                  close the open dialog (Esc never quits)
  Ctrl+Q               quit (File > Quit); asks first when the scene has unsaved changes
                       (edited materials, loaded probes); Ctrl+Q again quits; the window's
                       close button does the same
The panel has exposure (with an "auto" button: Reinhard's key value, the frame's log-average
luminance mapped to mid-grey 0.18, also used at start when no --exposure is given) and gamma
sliders, the probe switch, the wall-texture switch
(radiance | reflectance | texture | compare), material, environment rotation, tone mapper and
the HDR value under the cursor; Light > sun shadows lights with the probe's sun as a directional
light with a shadow map (off, and disabled, for a sky without a detected sun);
Light > Blend / time of day mixes two probes with a weight
(a sunny and an overcast sky give a hazy one) and slides through the scene's day of probes
(probes with a "time" in scene.json: neighbours cross-faded, the sun moved along its path);
Surfaces > Per-part materials sets each part's material:
diffuse (painted wood), glass with Fresnel (ior, tint), mirror or glossy metal (f0,
roughness), from presets or parameter by parameter; File > Save scene as writes the scene
with those materials to a scene.json folder (a user copy; the shipped scene is never
overwritten) that `relightviewer view --model FOLDER` opens again.
File opens probes, models and textures; Tools runs the
offline modules (merge exposures, stitch fisheye, convert probe, diffuse probe, reflectance
map) in the background with a progress bar and a cancel button.  Tools > Rectify wall photo
shows a photo (or the computed reflectance map): click the wall's corners top-left, top-right,
bottom-right, bottom-left, drag one to adjust (wheel: zoom, right-drag: pan), choose the size,
and Rectify maps the wall to a fronto-parallel texture loaded as the wall's reflectance map
(or saved); it also shows the corners as `relightviewer reflectance --rectify X1,Y1,...`.
Light > Background / environment strength: the background's strength, blur (the probe's
glossy levels) and opacity (the alpha of saved PNGs), and the environment's strength on the
model (the sun keeps its own); `render` has the same options.

Settings are remembered between sessions in settings.json in the user config folder
(~/.config/relightviewer on Linux; $RELIGHTVIEWER_CONFIG_DIR overrides it): exposure (one you
set; an automatic one is metered again), gamma, tone mapper, the background controls, the window
size, recent files and their folders, the screenshot folder.  --exposure, --gamma and --size
win over them; --no-settings starts from the defaults and remembers nothing.

Without a display (an SSH session, a container, CI) the same viewer, panel and all, runs
offscreen on EGL for its first frames and its picture is saved to relightviewer-view.png in
the current folder (numbered -2, -3, ... rather than replacing an earlier one); for the
interactive window use a desktop session or a virtual display:
  xvfb-run -a relightviewer
To render the scene alone (no panel) at any size and camera: relightviewer render -o shot.png

examples:
  relightviewer
  relightviewer view --probe sky.hdr --exposure -2
  relightviewer view --model house.obj --texture bricks.png --probe forest.exr --gamma 2.2
"""

WINDOWS = ("pyglet", "glfw", "headless")


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` → ``(1280, 720)``."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 1280x720, got {text!r}") from None
    if w < 64 or h < 64 or w > 16384 or h > 16384:
        raise argparse.ArgumentTypeError(f"size {w}x{h} out of range (64 … 16384 per side)")
    return w, h


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--probe", type=Path, metavar="F", help="light probe to open (any layout: .hdr/.exr)")
    parser.add_argument("--model", type=Path, metavar="F",
                        help="model to show (OBJ, glTF/GLB, PLY) or a scene folder / scene.json")
    parser.add_argument("--texture", type=Path, metavar="F",
                        help="hand-made wall texture (PNG/JPEG, sRGB) replacing the scene's")
    parser.add_argument("--exposure", type=float, default=None, metavar="E",
                        help="exposure in stops (default: automatic, from the first frame: its log-average "
                             "luminance mapped to mid-grey 0.18, the brightest 1%% left out; the panel's "
                             "'auto' button does it again)")
    parser.add_argument("--gamma", type=float, default=None, metavar="G",
                        help="display gamma > 0 (default: the last session's, else 2.2)")
    parser.add_argument("--window", choices=WINDOWS, default=None,
                        help="window library (default: pyglet, or without a display one offscreen picture "
                             "of the viewer); headless renders on EGL without showing anything")
    parser.add_argument("--size", type=parse_size, default=None, metavar="WxH",
                        help="window size (default: the last session's, else 1280x720)")
    parser.add_argument("--no-settings", action="store_true",
                        help="start from the default settings and remember nothing of this session (exposure, "
                        "gamma, tone mapper, background, window size, recent files, screenshot folder are "
                        "otherwise kept in settings.json in the user config folder, or $RELIGHTVIEWER_CONFIG_DIR)")
    # Test hook: play a JSON script of input events and exit (see relightviewer.gui.app.ScriptDriver).
    parser.add_argument("--script", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--no-vsync", dest="vsync", action="store_false", help=argparse.SUPPRESS)


def run(args) -> int:
    from relightviewer.errors import InputError

    if args.gamma is not None and not args.gamma > 0:
        raise InputError(f"--gamma must be > 0, got {args.gamma}")
    if args.exposure is not None and (args.exposure != args.exposure or abs(args.exposure) == float("inf")):
        raise InputError(f"--exposure must be a finite number of stops, got {args.exposure}")
    for name in ("probe", "model", "texture", "script"):
        path = getattr(args, name)
        if path is not None and not path.exists():
            raise InputError(f"{path}: no such file (--{name})")
    # Check for a display before importing the GL/ImGui stack (fast, one clear line).
    from relightviewer.gui.display import NoWindowError, check_display, has_display

    window, reason = args.window, None
    if window is None:
        window = "pyglet" if has_display() or args.script is not None else "headless"
        if window == "headless":
            reason = "no display"
    check_display(window)
    from relightviewer.gui.app import ViewerOptions, run_viewer

    def options(window: str, snapshot: Path | None):
        return ViewerOptions(
            probe=args.probe, model=args.model, texture=args.texture, exposure=args.exposure, gamma=args.gamma,
            window=window, size=args.size, script=args.script, vsync=args.vsync, snapshot=snapshot,
            settings=not args.no_settings,
        )  # fmt: skip

    if reason is None:
        try:
            return run_viewer(options(window, None))
        except NoWindowError as exc:
            cause = exc.__cause__
            text = str(cause).lower()
            # DISPLAY is set but no X server answers there (a stale `ssh -X` display): fall back
            # only then, when nothing of GLX was created (an EGL context after a GLX one kills
            # the process); a display that opens but has no GL 3.3 stays an error
            no_server = "nosuchdisplay" in type(cause).__name__.lower() or "open display" in text or \
                "cannot connect" in text  # fmt: skip
            if args.window is not None or args.script is not None or not no_server:
                raise
            reason = f"no window opens on display {os.environ.get('DISPLAY', '')!r} ({type(cause).__name__})"
    snapshot = _offscreen_path(args)
    status = run_viewer(options("headless", snapshot))
    if status == 0:
        shown = snapshot.name if snapshot.parent == Path.cwd() else str(snapshot)
        print(f"relightviewer: {reason}, so the viewer was rendered offscreen to {shown}")
        print("for the interactive window run it in a desktop session, or: xvfb-run -a relightviewer")
    return status


def _offscreen_path(args) -> Path:
    """``./relightviewer-view.png``, numbered (``-2``, ``-3``, ...) rather than replacing one."""
    from relightviewer.gui.display import OFFSCREEN_NAME
    from relightviewer.gui.state import next_free_path
    from relightviewer.imageio import check_outputs

    snapshot = next_free_path(Path.cwd() / OFFSCREEN_NAME)
    check_outputs([snapshot], [p for p in (args.probe, args.model, args.texture) if p is not None])
    return snapshot
