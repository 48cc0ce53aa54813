"""The viewer window: a moderngl-window ``WindowConfig`` with the 3D view and the ImGui panel.

Frame loop (:meth:`ViewerApp.on_render`): apply finished background jobs, build the UI, draw
the scene with the GL renderer (settings changes are uniform updates; nothing is re-uploaded
or recomputed per frame), read the HDR value under the cursor (one pixel, only when the cursor
or the view changed), draw the UI on top.  Screenshots are read back from the renderer's
own targets, so the PNG shows the tone-mapped view without the panel and the EXR holds the
linear HDR frame.

Input mapping: left-drag orbits, right- or middle-drag pans, the wheel zooms (all only when
the pointer is not over the panel), R resets the camera, 1/2/3 the front/side/top presets, H
toggles the shortcut overlay, F12 takes a screenshot, Esc closes the
open dialog (and nothing else: moderngl-window's close-on-Esc is switched off), Ctrl+Q quits —
asking first when the scene has unsaved changes (:meth:`AppState.ask_quit`), and so does the
window's close button.

A hidden test hook, ``relightviewer view --script FILE``, plays a JSON list of steps
(:class:`ScriptDriver`) through the same event handlers a real window calls, so the window
test under Xvfb exercises the real input path.
"""

from __future__ import annotations

import json
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import moderngl_window as mglw
import numpy as np
from imgui_bundle import imgui
from moderngl_window.timers.clock import Timer

from relightviewer.errors import InputError, RelightError
from relightviewer.gui import panels
from relightviewer.gui.backend import RendererBackend
from relightviewer.gui.display import NoWindowError, check_display
from relightviewer.gui.imgui_renderer import ImGuiRenderer
from relightviewer.gui.picker_texture import PickerTexture
from relightviewer.gui.settings import ViewerSettings
from relightviewer.gui.state import AppState
from relightviewer.gui.widgets import apply_style
from relightviewer.scene import MODEL_SUFFIXES

__all__ = ["ViewerOptions", "ViewerApp", "ScriptDriver", "run_viewer", "check_display", "WINDOW_CLASSES"]

WINDOW_CLASSES = ("pyglet", "glfw", "headless")
_UNDEFINED = "undefined"  # moderngl-window's value for a key a window library does not have


@dataclass
class ViewerOptions:
    """What ``relightviewer view`` was asked to show."""

    probe: Path | None = None
    model: Path | None = None
    texture: Path | None = None
    #: stops; None: set from the first complete frame (Reinhard's key value, the *auto* button)
    exposure: float | None = None
    #: None (and size None): the remembered value, else the default
    gamma: float | None = 2.2
    window: str = "pyglet"
    size: tuple[int, int] | None = (1280, 720)
    script: Path | None = None
    vsync: bool = True
    extra_inputs: list[Path] = field(default_factory=list)
    #: offscreen picture mode (no display): save the whole window, panel included, to this PNG
    #: once the files given are loaded and drawn, then quit
    snapshot: Path | None = None
    #: the longest the snapshot mode waits for background loads before saving what it shows
    snapshot_timeout: float = 120.0
    #: remember settings between sessions (gui/settings.py; ``view --no-settings``: False); never
    #: in the test-script and picture modes
    settings: bool = True
    #: the settings file once read (run_viewer reads it before the window opens)
    stored: ViewerSettings | None = None

    def remembered(self) -> ViewerSettings:
        """The settings to start from and remember (in memory only when not remembering)."""
        if self.stored is None:
            keep = self.settings and self.script is None and self.snapshot is None
            self.stored = ViewerSettings.default() if keep else ViewerSettings(None)
        return self.stored


class ViewerApp(mglw.WindowConfig):
    """The viewer's window configuration (created by :func:`run_viewer`)."""

    gl_version = (3, 3)
    title = "relightviewer"
    window_size = (1280, 720)
    aspect_ratio = None
    resizable = True
    vsync = True
    samples = 0
    clear_color = None

    def __init__(self, options: ViewerOptions | None = None, **kwargs):
        super().__init__(**kwargs)
        self.options = options or ViewerOptions()
        opts = self.options

        imgui.create_context()
        imgui.get_io().set_ini_filename(None)  # do not write imgui.ini into the user's folder
        apply_style()  # dark, with fields that stand out in the dialogs
        self.imgui = ImGuiRenderer(self.ctx)
        self._connect_clipboard()
        self.backend = RendererBackend(self.ctx)
        self.picker_texture = PickerTexture(self.ctx, self.imgui)  # the Rectify window's image
        inputs = [p for p in (opts.probe, opts.model, opts.texture) if p is not None]
        stored = opts.remembered()  # the look, recent files, screenshot folder of the last session
        settings = stored.render_settings(opts.exposure, opts.gamma)
        self.state = AppState(self.backend, settings=settings, camera=self.backend.framed_camera(),
                              inputs=inputs + list(opts.extra_inputs),
                              recent_path=stored if stored.path is not None else None)  # fmt: skip
        stored.apply(self.state)
        self.state.set_view_size(*self.wnd.buffer_size)
        # Files from the command line load like File > Open: in the background, errors in the
        # panel; applied in this order (the texture goes onto the new model, not the old scene).
        previous = None
        #: the command line's loads: one that fails makes the exit status 2 (the window shows why)
        self.startup_jobs: list = []
        self.startup_failed = False
        for action, path in (("open_model", opts.model), ("open_texture", opts.texture),
                             ("open_probe", opts.probe)):  # fmt: skip
            if path is not None:
                if action == "open_probe":
                    self.state.startup_probes.add(Path(path).stem)
                try:
                    previous = getattr(self.state, action)(path, after=previous)
                    self.startup_jobs.append(previous)
                except RelightError as exc:
                    self.state.error(str(exc))
                    self.startup_failed = True
        if opts.exposure is None and stored.get("exposure") is None:  # expose the first frame asked for
            self.state.request_auto_exposure(after=previous)
        self._closed = False
        #: the process exit status run_viewer returns (1 when a test script timed out)
        self.exit_status = 0
        self.grab_window_to: Path | None = None
        self.frames = 0
        self.frame_times: list[float] = []
        self._readout_key = None
        self._mouse_pos: tuple[float, float] | None = None
        self._key_map = self._make_key_map()
        self.script = ScriptDriver.load(opts.script, self) if opts.script else None
        self._snapshot_deadline = time.monotonic() + float(opts.snapshot_timeout)
        #: wall-clock (time.time) marks of the start-up, for benchmarks/bench_gui.py --startup:
        #: window (set by run_viewer), app (this object ready), first_frame (first frame drawn),
        #: idle (first frame with no job left: the default probe's sun split done)
        self.startup: dict[str, float] = {"app": time.time()}

    # -- frame ---------------------------------------------------------------------------------
    def on_render(self, time_s: float, frame_time: float) -> None:
        t0 = time.perf_counter()
        state = self.state
        state.poll()
        if self.script is not None:
            self.script.step()
        if self.options.snapshot is not None:
            self._snapshot_step()
        self.picker_texture.sync(state.picker)  # uploads only when another image was opened
        io = imgui.get_io()
        io.delta_time = max(frame_time, 1e-4)
        width, height = self.wnd.size
        buf_w, buf_h = self.wnd.buffer_size
        io.display_size = imgui.ImVec2(width, height)
        io.display_framebuffer_scale = imgui.ImVec2(buf_w / max(width, 1), buf_h / max(height, 1))
        state.set_view_size(buf_w, buf_h)

        imgui.new_frame()
        panels.draw_ui(state)
        imgui.render()

        self.wnd.use()
        if buf_w < 1 or buf_h < 1:  # minimised: nothing to draw into
            return
        try:
            self.backend.render(state.camera, state.settings, buf_w, buf_h, self.wnd.fbo)
        except RelightError as exc:  # e.g. a probe that vanished with its scene: show the current one
            state.error(str(exc))
            state.lighting.sync()
            self.backend.render(state.camera, state.settings, buf_w, buf_h, self.wnd.fbo)
        if state.auto_exposure_due():
            try:
                mask = self.backend.model_mask() if state.settings.show_model else None
                state.apply_auto_exposure(self.backend.read_hdr(), mask)
            except RelightError as exc:
                state.auto_exposure_pending = False
                state.error(str(exc))
        self._update_readout()
        request = state.screenshots.take_pending()
        if request is not None:
            try:
                ldr = self.backend.read_ldr()
                hdr = self.backend.read_hdr() if request.exr is not None else None
                state.screenshots.save(request, ldr, hdr)
            except RelightError as exc:
                state.error(str(exc))
        self.wnd.use()
        self.imgui.render(imgui.get_draw_data())
        if self.grab_window_to is not None:  # test hook: the whole window, panel included
            self._grab_window(self.grab_window_to)
            self.grab_window_to = None
        self.frames += 1
        if self.frames == 1:
            self.startup["first_frame"] = time.time()
        if "idle" not in self.startup and not state.jobs:
            self.startup["idle"] = time.time()
        self.frame_times.append(time.perf_counter() - t0)
        del self.frame_times[:-120]
        if self.frames % 15 == 0:  # the panel's readout: median of the last 60 frames' CPU+GPU-submit time
            state.set_frame_time(1000 * float(np.median(self.frame_times[-60:])))
        if state.quit_requested:
            self.wnd.close()

    def startup_load_failed(self) -> bool:
        """Whether a probe, model or texture given on the command line failed to load."""
        return self.startup_failed or any(job.state in ("failed", "cancelled") for job in self.startup_jobs)

    def _snapshot_step(self) -> None:
        """Offscreen picture mode: once the UI has been drawn (its font atlas is uploaded on the
        first frame) and no background load is running (the probe is prepared and shown), grab
        this frame — 3D view and panel — and quit."""
        if self.grab_window_to is not None or self.state.quit_requested:
            return
        if self.startup_load_failed() and not any(self.state.runner.holds(job) for job in self.startup_jobs):
            self._end_snapshot(failed=True)  # no picture to wait for: the default scene's jobs need not end
            return
        # every started job, the sun look-ups included: a picture with "30 % looking for the sun"
        # and a greyed sun-shadows checkbox is not what the viewer shows a moment later
        waiting = bool(self.state.jobs) or self.state.auto_exposure_pending
        if waiting and time.monotonic() > self._snapshot_deadline:
            print(f"relightviewer view: still loading after {self.options.snapshot_timeout:.0f} s; "
                  "saving what is shown", file=sys.stderr)  # fmt: skip
            waiting = False
        if self.frames >= 2 and not waiting:
            self._end_snapshot(failed=self.startup_load_failed())

    def _end_snapshot(self, failed: bool) -> None:
        """Grab this frame (unless a command-line file ``failed``: exit 2 with the reason and no
        picture of a scene the user did not ask for), print the panel's errors, quit."""
        if not failed:
            self.grab_window_to = Path(self.options.snapshot)
        for m in self.state.messages:  # a file that failed to load: say so on the console too
            if m.level == "error":
                print(f"relightviewer view: error: {m.text}" if failed else f"relightviewer view: {m.text}",
                      file=sys.stderr)  # fmt: skip
        if failed:
            self.exit_status = 2
        self.state.request_quit()

    def _grab_window(self, path: Path) -> None:
        from relightviewer.imageio import write_image

        w, h = self.wnd.buffer_size
        data = self.wnd.fbo.read(viewport=(0, 0, w, h), components=3)
        write_image(path, np.flipud(np.frombuffer(data, np.uint8).reshape(h, w, 3)))

    def _update_readout(self) -> None:
        pos = self._mouse_pos
        io = imgui.get_io()
        if pos is None or io.want_capture_mouse:
            self.state.set_readout(None, None)
            self._readout_key = None
            return
        key = (pos, self.state.revision, self.backend.revision)
        if key == self._readout_key:
            return
        self._readout_key = key
        scale = self.wnd.buffer_size[0] / max(self.wnd.size[0], 1)
        x, y = pos[0] * scale, pos[1] * scale
        value = self.backend.hdr_at(x, y)
        self.state.set_readout((x, y), value)

    def on_resize(self, width: int, height: int) -> None:
        self.state.set_view_size(*self.wnd.buffer_size)

    def on_close(self) -> None:
        """Cancel running jobs and free the UI's GPU objects (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        stored = self.options.remembered()
        if stored.path is not None:
            stored.remember(self.state, tuple(self.wnd.size))
            stored.save()
        self.state.runner.cancel_all()
        self.state.runner.wait_all(2.0)
        self.picker_texture.release()
        self.imgui.shutdown()
        self.backend.release()

    def _connect_clipboard(self) -> None:
        """Ctrl+C / Ctrl+V in text fields use the desktop clipboard (pyglet or glfw); without one
        ImGui keeps its own in-app clipboard."""
        native = getattr(self.wnd, "_window", None)
        if native is None:
            return
        if self.options.window == "glfw":
            import glfw

            def get_text(_ctx) -> str:
                try:
                    return (glfw.get_clipboard_string(native) or b"").decode("utf-8", "replace")
                except Exception:  # noqa: BLE001 - a clipboard failure must not reach ImGui's C++ caller
                    return ""

            def set_text(_ctx, text: str) -> None:
                try:
                    glfw.set_clipboard_string(native, text)
                except Exception as exc:  # noqa: BLE001
                    print(f"relightviewer view: clipboard: {exc}", file=sys.stderr)
        elif hasattr(native, "get_clipboard_text"):

            def get_text(_ctx) -> str:
                try:
                    return native.get_clipboard_text() or ""
                except Exception:  # noqa: BLE001
                    return ""

            def set_text(_ctx, text: str) -> None:
                try:
                    native.set_clipboard_text(text)
                except Exception as exc:  # noqa: BLE001
                    print(f"relightviewer view: clipboard: {exc}", file=sys.stderr)
        else:
            return
        platform_io = imgui.get_platform_io()
        platform_io.platform_get_clipboard_text_fn = get_text
        platform_io.platform_set_clipboard_text_fn = set_text

    # -- input ---------------------------------------------------------------------------------
    def on_files_dropped_event(self, x: int, y: int, paths: list) -> None:
        """Files dropped on the window open by kind: probes (.hdr/.exr), models, textures."""
        for path in paths:
            path = Path(path)
            suffix = path.suffix.lower()
            try:
                if suffix in (".hdr", ".pic", ".rgbe", ".exr"):
                    self.state.open_probe(path)
                elif suffix in MODEL_SUFFIXES or suffix == ".json" or path.is_dir():
                    self.state.open_model(path)
                elif suffix in (".png", ".jpg", ".jpeg", ".tif", ".tiff"):
                    self.state.open_texture(path)
                else:
                    self.state.error(f"{path}: dropped file of unknown kind (probe .hdr/.exr, model, or image)")
            except RelightError as exc:
                self.state.error(str(exc))

    def _button(self, button: int) -> tuple[int, str] | None:
        mouse = self.wnd.mouse
        if button == mouse.left:
            return 0, "left"
        if button == mouse.right:
            return 1, "right"
        if button == mouse.middle:
            return 2, "middle"
        return None

    def on_mouse_position_event(self, x: int, y: int, dx: int, dy: int) -> None:
        imgui.get_io().add_mouse_pos_event(float(x), float(y))
        self._mouse_pos = (float(x), float(y))

    def on_mouse_press_event(self, x: int, y: int, button: int) -> None:
        io = imgui.get_io()
        io.add_mouse_pos_event(float(x), float(y))
        self._mouse_pos = (float(x), float(y))
        mapped = self._button(button)
        if mapped is None:
            return
        io.add_mouse_button_event(mapped[0], True)
        if not io.want_capture_mouse:
            self.state.mouse_press(mapped[1])

    def on_mouse_release_event(self, x: int, y: int, button: int) -> None:
        io = imgui.get_io()
        io.add_mouse_pos_event(float(x), float(y))
        mapped = self._button(button)
        if mapped is None:
            return
        io.add_mouse_button_event(mapped[0], False)
        self.state.mouse_release(mapped[1])

    def on_mouse_drag_event(self, x: int, y: int, dx: int, dy: int) -> None:
        imgui.get_io().add_mouse_pos_event(float(x), float(y))
        self._mouse_pos = (float(x), float(y))
        self.state.mouse_drag(dx, dy)

    def on_mouse_scroll_event(self, x_offset: float, y_offset: float) -> None:
        io = imgui.get_io()
        io.add_mouse_wheel_event(float(x_offset), float(y_offset))
        if not io.want_capture_mouse:
            self.state.scroll(y_offset)

    def on_unicode_char_entered(self, char: str) -> None:
        panels.input_character(self.state, ord(char))

    def _make_key_map(self) -> dict:
        keys = self.wnd.keys
        pairs = {
            "TAB": imgui.Key.tab, "LEFT": imgui.Key.left_arrow, "RIGHT": imgui.Key.right_arrow,
            "UP": imgui.Key.up_arrow, "DOWN": imgui.Key.down_arrow, "PAGE_UP": imgui.Key.page_up,
            "PAGE_DOWN": imgui.Key.page_down, "HOME": imgui.Key.home, "END": imgui.Key.end,
            "DELETE": imgui.Key.delete, "SPACE": imgui.Key.space, "BACKSPACE": imgui.Key.backspace,
            "ENTER": imgui.Key.enter, "ESCAPE": imgui.Key.escape, "A": imgui.Key.a, "C": imgui.Key.c,
            "V": imgui.Key.v, "X": imgui.Key.x, "Y": imgui.Key.y, "Z": imgui.Key.z,
        }  # fmt: skip
        # the headless window has no key codes (all "undefined"): map nothing there
        return {getattr(keys, name): key for name, key in pairs.items()
                if getattr(keys, name, _UNDEFINED) != _UNDEFINED}  # fmt: skip

    def on_key_event(self, key, action, modifiers) -> None:
        io = imgui.get_io()
        keys = self.wnd.keys
        if key == _UNDEFINED:
            return
        down = action == keys.ACTION_PRESS
        io.add_key_event(imgui.Key.mod_ctrl, bool(modifiers.ctrl))
        io.add_key_event(imgui.Key.mod_shift, bool(modifiers.shift))
        io.add_key_event(imgui.Key.mod_alt, bool(modifiers.alt))
        if key in self._key_map:
            io.add_key_event(self._key_map[key], down)
        if not down:
            return
        # Esc and Ctrl+Q act even while a dialog's text field has the keyboard
        if key == keys.ESCAPE:
            if self.state.dialog is not None:
                self.state.close_dialog()
            return  # never quits
        if key == keys.Q and modifiers.ctrl:
            self.state.ask_quit()
            return
        if io.want_capture_keyboard:
            return
        presets = {keys.NUMBER_1: "front", keys.NUMBER_2: "side", keys.NUMBER_3: "top"}
        if key == keys.R and not modifiers.ctrl:
            self.state.reset_camera()
        elif key == keys.H and not modifiers.ctrl:
            self.state.toggle_shortcuts()
        elif key in presets and not modifiers.ctrl:
            self.state.camera_preset(presets[key])
        elif key == keys.F12:
            try:
                self.state.screenshots.request()
            except RelightError as exc:
                self.state.error(str(exc))


class ScriptDriver:
    """Plays a test script through the window's own event handlers, one step at a time.

    The script is JSON: ``{"timeout": seconds, "steps": [...]}`` (or just the list).  Steps:

    - ``{"wait": N}``: N frames; ``{"wait_jobs": seconds}``: until background jobs finished;
      ``{"wait_file": path}``: until that file exists (an outside driver, e.g. xdotool sending real
      key events, says it is done) — the script's timeout still applies;
    - ``{"move": [x, y]}``: pointer to window pixel (x, y), top-left origin;
    - ``{"drag": {"button": "left", "from": [x, y], "to": [x, y], "steps": 8}}``: press, move in
      steps (one event per frame), release — the camera sees it as a user's drag;
    - ``{"click_item": {"item": "exposure", "fx": 0.75}}``: click a panel control at a fraction of
      its width (and ``fy`` of its height, default the middle; the panels record control
      rectangles in ``state.ui_rects``, e.g. ``rectify_canvas`` for the corner picker's image);
    - ``{"drag_item": {"item": "exposure", "dx": -150}}``: a left-drag from a control's centre;
    - ``{"scroll": {"at": [x, y], "steps": 2}}``; ``{"key": "R"}``; ``{"drop": [paths]}`` (files
      dropped on the window); ``{"key": "ctrl+q"}`` with modifiers;
    - ``{"close_window": true}``: the window's close button (pyglet's on_close event);
    - ``{"call": ["set_exposure", 2.0]}``: call an :class:`AppState` method directly;
    - ``{"screenshot": {"png": path, "exr": bool}}``: like the screenshot button;
    - ``{"grab_window": path}``: PNG of the whole window (3D view and panel) after this frame;
    - ``{"report": path}``: write ``state.snapshot()`` plus frame statistics as JSON;
    - ``{"quit": true}``.  The window quits after the last step or at the timeout.
    """

    def __init__(self, steps: list, app: ViewerApp, timeout: float = 60.0):
        self.app = app
        self.pending: list = []  # expanded per-frame actions
        self.steps = list(steps)
        self.deadline = time.monotonic() + float(timeout)
        self._wait_frames = 0
        self._wait_jobs_until: float | None = None
        self._wait_file: Path | None = None

    @classmethod
    def load(cls, path: Path, app: ViewerApp) -> ScriptDriver:
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise InputError(f"{path}: cannot read the script ({exc.strerror})") from exc
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: not valid JSON ({exc})") from exc
        if isinstance(data, list):
            data = {"steps": data}
        return cls(data.get("steps", []), app, data.get("timeout", 60.0))

    def step(self) -> None:
        """Called once per frame, before the UI is built."""
        app = self.app
        if time.monotonic() > self.deadline:
            print("relightviewer view: script timed out", file=sys.stderr)
            app.exit_status = 1
            app.state.request_quit()
            return
        if self._wait_frames > 0:
            self._wait_frames -= 1
            return
        if self._wait_file is not None:
            if not self._wait_file.exists():
                return
            self._wait_file = None
        if self._wait_jobs_until is not None:
            if app.state.jobs and time.monotonic() < self._wait_jobs_until:
                return
            self._wait_jobs_until = None
            app.state.poll()
        if self.pending:
            self.pending.pop(0)()
            return
        if not self.steps:
            app.state.request_quit()
            return
        self._expand(self.steps.pop(0))

    def _button_code(self, name: str) -> int:
        return {"left": self.app.wnd.mouse.left, "right": self.app.wnd.mouse.right,
                "middle": self.app.wnd.mouse.middle}[name]  # fmt: skip

    def _drag(self, button: str, start, end, steps: int) -> None:
        app, code = self.app, self._button_code(button)
        (x0, y0), (x1, y1) = start, end
        self.pending.append(lambda: app.on_mouse_position_event(x0, y0, 0, 0))
        self.pending.append(lambda: app.on_mouse_press_event(x0, y0, code))
        last = [x0, y0]
        for i in range(1, steps + 1):
            x = round(x0 + (x1 - x0) * i / steps)
            y = round(y0 + (y1 - y0) * i / steps)

            def move(x=x, y=y):
                app.on_mouse_drag_event(x, y, x - last[0], y - last[1])
                last[:] = [x, y]

            self.pending.append(move)
        self.pending.append(lambda: app.on_mouse_release_event(x1, y1, code))

    def _expand(self, step: dict) -> None:
        app, state = self.app, self.app.state
        if "wait" in step:
            self._wait_frames = int(step["wait"])
        elif "wait_jobs" in step:
            self._wait_jobs_until = time.monotonic() + float(step["wait_jobs"])
        elif "wait_file" in step:
            self._wait_file = Path(step["wait_file"])
        elif "move" in step:
            x, y = step["move"]
            app.on_mouse_position_event(x, y, 0, 0)
        elif "drag" in step:
            d = step["drag"]
            self._drag(d.get("button", "left"), d["from"], d["to"], int(d.get("steps", 8)))
        elif "click_item" in step:
            c = step["click_item"]
            rect = state.ui_rects.get(c["item"])
            if rect is None:
                raise RuntimeError(f"script: no control {c['item']!r} on screen; known: {sorted(state.ui_rects)}")
            x = rect[0] + float(c.get("fx", 0.5)) * (rect[2] - rect[0])
            y = rect[1] + float(c.get("fy", 0.5)) * (rect[3] - rect[1])
            code = self._button_code("left")
            self.pending += [
                lambda: app.on_mouse_position_event(x, y, 0, 0),
                lambda: app.on_mouse_press_event(x, y, code),
                lambda: app.on_mouse_release_event(x, y, code),
            ]
        elif "drag_item" in step:  # press on a panel control's centre, move by (dx, dy), release
            c = step["drag_item"]
            rect = state.ui_rects.get(c["item"])
            if rect is None:
                raise RuntimeError(f"script: no control {c['item']!r} on screen; known: {sorted(state.ui_rects)}")
            x, y = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
            self._drag("left", (x, y), (x + float(c.get("dx", 0)), y + float(c.get("dy", 0))), int(c.get("steps", 8)))
        elif "drop" in step:
            app.on_files_dropped_event(0, 0, [str(p) for p in step["drop"]])
        elif "scroll" in step:
            s = step["scroll"]
            x, y = s.get("at", (state.view_size[0] / 2, state.view_size[1] / 2))
            app.on_mouse_position_event(x, y, 0, 0)
            self.pending.append(lambda: app.on_mouse_scroll_event(0.0, float(s.get("steps", 1))))
        elif "key" in step:
            keys = app.wnd.keys
            *held, name = str(step["key"]).split("+")
            key = getattr(keys, name.upper(), _UNDEFINED)
            if key == _UNDEFINED:
                raise RuntimeError(f"script: key {step['key']!r} has no code in a {app.options.window} window")
            held = {m.lower() for m in held}
            mods = type("Mods", (), {m: m in held for m in ("ctrl", "shift", "alt")})()
            app.on_key_event(key, keys.ACTION_PRESS, mods)
            self.pending.append(lambda: app.on_key_event(key, keys.ACTION_RELEASE, mods))
        elif "call" in step:
            name, *args = step["call"]
            target = state
            for attr in name.split("."):  # "lighting.set_blend": a method of the lighting controls
                target = getattr(target, attr)
            target(*args)
        elif "screenshot" in step:
            s = step["screenshot"]
            state.screenshots.request(s["png"], bool(s.get("exr", False)))
        elif "grab_window" in step:
            app.grab_window_to = Path(step["grab_window"])
        elif "report" in step:
            report = state.snapshot()
            report["frames"] = app.frames
            report["frame_ms_median"] = 1000 * float(np.median(app.frame_times)) if app.frame_times else None
            report["imgui"] = dict(app.imgui.stats)
            report["ui_rects"] = {k: list(v) for k, v in state.ui_rects.items()}
            report["startup"] = dict(app.startup)
            Path(step["report"]).write_text(json.dumps(report, indent=1, default=str), encoding="utf-8")
        elif "close_window" in step:  # what pyglet does on the desktop's WM_DELETE_WINDOW (close button)
            native = getattr(app.wnd, "_window", None)
            if native is None or app.options.window != "pyglet":
                raise RuntimeError("script: close_window needs a pyglet window")
            native.dispatch_event("on_close")
        elif step.get("quit"):
            state.request_quit()
        else:
            raise RuntimeError(f"script: unknown step {step!r}")


def _route_window_close(window, app: ViewerApp, kind: str) -> None:
    """The window's close button (the desktop's WM_DELETE_WINDOW) acts like Ctrl+Q: it asks first
    when the scene has unsaved changes, and the window closes after the frame, through the same
    path (moderngl-window's own handler would release the GL objects at once and close)."""
    native = getattr(window, "_window", None)
    if native is None:  # headless: no close button
        return
    if kind == "pyglet":
        import pyglet

        def on_close():
            app.state.ask_quit()
            return pyglet.event.EVENT_HANDLED  # never the default close; on_render closes after a quit

        native.push_handlers(on_close=on_close)
    elif kind == "glfw":
        import glfw

        def close_callback(handle) -> None:
            glfw.set_window_should_close(handle, False)
            app.state.ask_quit()

        glfw.set_window_close_callback(native, close_callback)


def run_viewer(options: ViewerOptions) -> int:
    """Open the window and run until it is closed; returns the exit status."""
    if options.window not in WINDOW_CLASSES:
        raise InputError(f"--window must be one of {', '.join(WINDOW_CLASSES)}; got {options.window!r}")
    check_display(options.window)
    size = options.size or options.remembered().window_size() or ViewerApp.window_size
    kwargs = dict(
        title=ViewerApp.title, size=tuple(size), fullscreen=False, resizable=ViewerApp.resizable,
        visible=True, gl_version=ViewerApp.gl_version, aspect_ratio=None, vsync=options.vsync,
        samples=ViewerApp.samples, cursor=True,
    )  # fmt: skip
    if options.window == "headless":
        kwargs["backend"] = "egl"
        if options.script is None and options.snapshot is None:
            print("relightviewer view: headless window (EGL): rendering offscreen until interrupted (Ctrl+C)",
                  file=sys.stderr)  # fmt: skip
    try:
        with warnings.catch_warnings():  # glfw also warns what it then raises: say it once
            warnings.simplefilter("ignore")
            # importing pyglet's window module already connects to the display
            window_cls = mglw.get_local_window_cls(options.window)
            window = window_cls(**kwargs)
        window.exit_key = None  # Esc closes a dialog, never the app (Ctrl+Q quits, asking first)
    except Exception as exc:  # pyglet/glfw raise their own types for "no display", "no GL 3.3"
        if options.window == "headless":
            what = "no display, and " if options.snapshot is not None else ""
            raise InputError(
                f"{what}offscreen rendering through EGL is not available ({type(exc).__name__}: {exc}); "
                "install EGL with Mesa (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) "
                "or run in a desktop session"
            ) from exc
        display = os.environ.get("DISPLAY", "")
        raise NoWindowError(
            f"cannot open a {options.window} window (display {display!r}): {type(exc).__name__}: {exc}; "
            "`relightviewer render -o shot.png` renders offscreen"
        ) from exc
    window_shown = time.time()
    mglw.activate_context(window=window)
    timer = Timer()
    app = ViewerApp(options=options, ctx=window.ctx, wnd=window, timer=timer)
    app.startup["window"] = window_shown
    window.config = app
    _route_window_close(window, app, options.window)
    window.swap_buffers()
    window.set_default_viewport()
    timer.start()
    try:
        while not window.is_closing:
            now, delta = timer.next_frame()
            window.use()
            window.render(now, delta)
            if not window.is_closing:
                window.swap_buffers()
    finally:
        timer.stop()
        app.on_close()
        window.destroy()
    if app.exit_status == 0 and app.startup_load_failed():
        return 2  # a file given on the command line could not be opened (the panel said why)
    return app.exit_status

