"""Shared plumbing of the GUI tests that run GL in a child process.

Two halves:

* the pytest side: :func:`run_gl_script` runs an EGL test script in a fresh interpreter (so an EGL
  context never meets a GLX window in one process, DESIGN.md "Headless GL facts") and skips when the
  script reports that no EGL context could be made; :func:`run_viewer_script` plays a ``--script``
  through the real viewer window under ``xvfb-run`` (skipped without it); :func:`img` reads a
  screenshot back as 0..255 codes;
* the child side, imported by the scripts (this folder is their ``sys.argv[1]``):
  :func:`egl_context` (or the skip report and exit) and :func:`imgui_headless` (an ImGui context
  with the project's renderer and a display of the given size).

Only the child side imports moderngl / imgui, inside the functions.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from relightviewer.imageio import read_image

__all__ = ["HERE", "egl_context", "img", "imgui_headless", "run_gl_script", "run_viewer_script"]

#: this folder: the scripts' ``sys.argv[1]``, put on their ``sys.path`` to import this module
HERE = str(Path(__file__).resolve().parent)


def run_gl_script(script: str, *args: str, timeout: float = 120) -> dict:
    """Run ``script`` as ``python -c script HERE *args`` and return the JSON of its last stdout line.

    The test fails when the script exits non-zero (its stderr is the message) and is skipped when the
    script printed ``{"skip": reason}`` (no EGL context on this machine).
    """
    proc = subprocess.run([sys.executable, "-c", script, HERE, *args], capture_output=True, text=True,
                          timeout=timeout)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    if "skip" in data:
        pytest.skip(data["skip"])
    return data


def run_viewer_script(d: Path, steps: list[dict], size: tuple[int, int], exposure: float
                      ) -> subprocess.CompletedProcess:  # fmt: skip
    """Play ``steps`` through ``relightviewer view --script`` under Xvfb, in folder ``d``.

    The window is ``size`` = (width, height) pixels, vsync off, started at ``exposure`` stops. The
    test is skipped without ``xvfb-run`` and fails when the viewer exits non-zero.
    """
    if shutil.which("xvfb-run") is None:
        pytest.skip("xvfb-run is not installed (apt-get install xvfb); the window test needs a virtual display")
    script = d / "script.json"
    script.write_text(json.dumps({"timeout": 90, "steps": steps}))
    env = dict(os.environ)
    env.pop("MODERNGL_WINDOW", None)
    cmd = [
        "xvfb-run", "-a", "-s", "-screen 0 1280x800x24",
        sys.executable, "-m", "relightviewer", "view", "--size", f"{size[0]}x{size[1]}",
        "--script", str(script), "--no-vsync", "--exposure", f"{exposure:g}",
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=env, cwd=d)
    assert proc.returncode == 0, f"viewer failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def img(path: Path) -> np.ndarray:
    """A screenshot read back as float codes 0..255, shape (H, W, 3)."""
    return (read_image(path) * 255).round()


def egl_context():
    """A standalone EGL moderngl context; without one print ``{"skip": ...}`` and exit 0 (child side)."""
    import moderngl

    try:
        return moderngl.create_context(standalone=True, backend="egl")
    except Exception as exc:
        print(json.dumps({"skip": f"no EGL context: {exc}"}))
        sys.exit(0)


def imgui_headless(ctx, width: int, height: int):
    """Create the ImGui context (no ini file) and the project's renderer on ``ctx`` (child side).

    Returns ``(renderer, io)`` with ``io.display_size`` = (width, height) and a 60 Hz frame time.
    """
    from imgui_bundle import imgui

    from relightviewer.gui.imgui_renderer import ImGuiRenderer

    imgui.create_context()
    imgui.get_io().set_ini_filename(None)
    renderer = ImGuiRenderer(ctx)
    io = imgui.get_io()
    io.display_size = imgui.ImVec2(width, height)
    io.delta_time = 1 / 60
    return renderer, io


def panel_frames(fbo, renderer, io, state, before=None):
    """``(frame, click)`` drawing the app's panels for ``state`` into ``fbo`` (child side).

    ``frame(events=())`` runs the ``events`` (callables, e.g. ``io.add_mouse_pos_event``), then
    ``before()`` when given, draws one ImGui frame of :func:`relightviewer.gui.panels.draw_ui` over
    a black clear and returns the framebuffer as an (H, W, 3) uint8 array, top row first.
    ``click(x, y)``: three frames — the pointer moved to (x, y), the left button down, up.
    """
    from imgui_bundle import imgui

    from relightviewer.gui import panels

    width, height = fbo.size

    def frame(events=()):
        for e in events:
            e()
        if before is not None:
            before()
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        imgui.new_frame()
        panels.draw_ui(state)
        imgui.render()
        renderer.render(imgui.get_draw_data())
        return np.frombuffer(fbo.read(components=3), np.uint8).reshape(height, width, 3)[::-1]

    def click(x, y):
        frame([lambda: io.add_mouse_pos_event(x, y)])
        frame([lambda: io.add_mouse_button_event(0, True)])
        frame([lambda: io.add_mouse_button_event(0, False)])

    return frame, click
