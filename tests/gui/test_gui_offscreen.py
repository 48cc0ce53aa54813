"""Plain ``relightviewer`` on a machine without a display (the README's first command).

It runs the real viewer — panel and all, default scene — in moderngl-window's headless EGL
window for its first frames, saves what it shows to ``relightviewer-view.png`` in the current
folder (numbered rather than replaced), prints two lines and exits 0.  A window library asked
for by name still needs a display (one error line, exit 2), and so does a machine without EGL.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from relightviewer.gui.display import OFFSCREEN_NAME
from relightviewer.imageio import read_image

pytestmark = [pytest.mark.gl, pytest.mark.slow]  # a GL child process per module (3-10 s)

NO_DISPLAY = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MODERNGL_WINDOW")}


def _run(args, cwd, env=NO_DISPLAY, timeout=120):
    return subprocess.run([sys.executable, "-m", "relightviewer", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=cwd)  # fmt: skip


@pytest.fixture(scope="module")
def offscreen(tmp_path_factory):
    d = tmp_path_factory.mktemp("offscreen")
    first = _run([], d)
    if first.returncode == 2 and "EGL" in first.stderr:
        pytest.skip(f"no EGL on this machine: {first.stderr.strip()}")
    second = _run(["--size", "640x400"], d)
    return d, first, second


def test_bare_command_renders_the_viewer_offscreen_and_exits_0(offscreen):
    d, first, _ = offscreen
    assert first.returncode == 0, first.stderr
    assert "Traceback" not in first.stderr
    lines = first.stdout.strip().splitlines()
    assert len(lines) == 2, first.stdout
    assert "no display" in lines[0] and OFFSCREEN_NAME in lines[0]
    assert "xvfb-run -a relightviewer" in lines[1] and "desktop" in lines[1]
    assert (d / OFFSCREEN_NAME).is_file()


def test_second_run_is_numbered_not_replaced(offscreen):
    d, first, second = offscreen
    assert second.returncode == 0, second.stderr
    numbered = d / OFFSCREEN_NAME.replace(".png", "-2.png")
    assert numbered.name in second.stdout
    a, b = read_image(d / OFFSCREEN_NAME), read_image(numbered)
    assert a.shape == (720, 1280, 3) and b.shape == (400, 640, 3)  # --size applies; the first kept


def test_picture_is_the_viewer_with_its_panel(offscreen):
    d, _, _ = offscreen
    img = (read_image(d / OFFSCREEN_NAME) * 255).round()
    # the 3D view: the default scene, not a flat colour
    view = img[100:, 400:]
    assert view.std() > 10 and len(np.unique(view.reshape(-1, 3), axis=0)) > 500
    # the menu bar across the top and the panel at the top left are ImGui's dark window colours
    assert img[2:16, 400:].mean() < 60
    panel = img[60:480, 12:320]
    assert (panel.max(axis=2) < 70).mean() > 0.6
    # ... with text in it (bright glyph pixels) and its blue title bar
    assert ((panel.min(axis=2) > 180).mean()) > 0.005
    title = img[30:42, 40:300]
    assert title[..., 2].mean() > title[..., 0].mean() + 30
    # and the view outside the panel is not covered
    assert (img[200:, 500:].max(axis=2) < 70).mean() < 0.2


def test_picture_waits_for_the_started_jobs(offscreen):
    """The snapshot is taken once every started job (the sun look-up too) has finished: no "Jobs"
    progress bar (ImGui's amber histogram colour) anywhere in the picture (the jobs window sits at
    the bottom right of the view)."""
    d, _, _ = offscreen
    img = (read_image(d / OFFSCREEN_NAME) * 255).round()[24:]
    amber = (img[..., 0] > 200) & (img[..., 1] > 140) & (img[..., 1] < 200) & (img[..., 2] < 40)
    assert amber.sum() < 20, int(amber.sum())


MODEL_MASK = textwrap.dedent(
    r"""
    import json, sys
    import moderngl
    import numpy as np
    from relightviewer.gui.backend import RendererBackend
    from relightviewer.render.settings import RenderSettings
    w, h = 1280, 720
    ctx = moderngl.create_context(standalone=True, backend="egl")
    backend = RendererBackend(ctx)
    camera, fbo = backend.framed_camera(), ctx.simple_framebuffer((w, h))
    frames = []
    for show in (False, True):  # the model last: ldr0 below is its frame
        backend.render(camera, RenderSettings(show_model=show), w, h, fbo)
        frames.append(backend.read_hdr())
    ldr0 = backend.renderer.read_ldr(RenderSettings())  # exposure 0, for the record
    mask = np.abs(frames[1] - frames[0]).max(axis=2) > 1e-6 * float(frames[1].max())
    np.save(sys.argv[1], mask)
    print(json.dumps({"saturated_at_0": float((ldr0[mask].max(axis=1) >= 255).mean())}))
    """
)


def test_default_scene_is_auto_exposed_not_saturated(offscreen, tmp_path):
    """No --exposure: the exposure comes from the first frame (key 0.18), so the default scene —
    whose probes are in units of 10^4 cd/m^2 — is not burnt out: < 10 % of its model pixels at 255,
    and not dark either."""
    d, _, _ = offscreen
    mask_file = tmp_path / "mask.npy"
    proc = subprocess.run([sys.executable, "-c", MODEL_MASK, str(mask_file)], capture_output=True, text=True,
                          timeout=120, env=NO_DISPLAY)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    mask = np.load(mask_file)
    mask[:, :400] = False  # under the panel
    mask[:24] = False  # under the menu bar
    assert mask.mean() > 0.2  # the building and its ground fill much of the view
    img = np.rint(read_image(d / OFFSCREEN_NAME) * 255)
    model = img[mask]
    saturated = float((model.max(axis=1) >= 255).mean())
    assert saturated < 0.10, (saturated, json.loads(proc.stdout))
    assert 50 < model.mean() < 200  # mid-grey key: a normally exposed picture


def test_display_without_a_server_also_falls_back_to_offscreen(tmp_path):
    """DISPLAY set but nothing behind it (a stale ``ssh -X`` display): the same offscreen picture."""
    env = dict(NO_DISPLAY, DISPLAY=":5987")
    proc = _run([], tmp_path, env=env)
    if proc.returncode == 2 and "EGL" in proc.stderr:
        pytest.skip(f"no EGL on this machine: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 2 and "':5987'" in lines[0] and OFFSCREEN_NAME in lines[0]
    assert read_image(tmp_path / OFFSCREEN_NAME).shape == (720, 1280, 3)
    # asked for by name, that window library still fails with one line
    named = _run(["view", "--window", "pyglet"], tmp_path, env=env, timeout=60)
    assert named.returncode == 2 and len(named.stderr.strip().splitlines()) == 1
    assert "cannot open a pyglet window" in named.stderr


def test_named_window_library_without_display_is_one_error_line(tmp_path):
    proc = _run(["view", "--window", "pyglet"], tmp_path, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "no display" in lines[0] and "xvfb-run" in lines[0]
    assert proc.stdout == "" and not list(tmp_path.iterdir())


def test_no_egl_either_is_one_error_line(tmp_path):
    # glvnd's libEGL with no vendor library finds no EGL device (Mesa's EGL is not loaded)
    env = dict(NO_DISPLAY, __EGL_VENDOR_LIBRARY_FILENAMES=str(tmp_path / "none.json"))
    probe = subprocess.run(
        [sys.executable, "-c", "import moderngl; moderngl.create_context(standalone=True, backend='egl')"],
        capture_output=True, text=True, timeout=60, env=env,
    )  # fmt: skip
    if probe.returncode == 0:
        pytest.skip("cannot switch EGL off here (libEGL is not glvnd's)")
    proc = _run([], tmp_path, env=env, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "no display" in lines[0] and "EGL" in lines[0] and "libegl" in lines[0].lower()
    assert "Traceback" not in proc.stderr and not (tmp_path / OFFSCREEN_NAME).exists()
