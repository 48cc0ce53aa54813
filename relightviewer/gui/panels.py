"""ImGui panels of the viewer: functions of :class:`relightviewer.gui.state.AppState`.

Each function draws with ImGui and turns what the user did into calls of the state's methods;
there is no logic here beyond layout.  :func:`draw_ui` draws everything for one frame.  Item
rectangles of the main controls are recorded in ``state.ui_rects`` (label → ``(x0, y0, x1,
y1)`` in window pixels) so the viewer's test-script hook can click and drag them like a user.
"""

from __future__ import annotations

from imgui_bundle import imgui

from relightviewer.gui import diagnostics, tools
from relightviewer.gui.lighting_panel import (
    draw_background_controls,
    draw_lighting_mix,
    draw_probe_switch,
    draw_sun_shadows,
)
from relightviewer.gui.state import (
    CAMERA_PRESETS,
    EXPOSURE_DRAG_SPEED,
    EXPOSURE_RANGE,
    GAMMA_RANGE,
    MATERIAL_PARAM_RANGES,
    MATERIAL_PARAMS,
    MATERIAL_PRESETS,
    SHORTCUTS,
    TEXTURE_SLOTS,
    AppState,
)
from relightviewer.gui.widgets import DIM as _DIM
from relightviewer.gui.widgets import ERROR as _ERROR
from relightviewer.gui.widgets import INFO as _INFO
from relightviewer.gui.widgets import PANEL_WIDTH
from relightviewer.gui.widgets import combo as _combo
from relightviewer.gui.widgets import guard as _guard
from relightviewer.gui.widgets import record as _record
from relightviewer.render.settings import MATERIAL_OVERRIDES, SHADINGS, TONEMAPS, WALL_MODES

__all__ = ["draw_ui", "input_character", "draw_menu_bar", "draw_panel", "draw_parts", "draw_lighting_mix",
           "draw_sun_shadows", "draw_dialog", "draw_shortcuts", "draw_activity", "draw_jobs", "draw_rectify_window",
           "PANEL_WIDTH"]  # fmt: skip

_WALL_LABELS = {"radiance": "radiance map", "reflectance": "reflectance map", "texture": "hand-made texture",
                "compare": "compare (thirds)"}  # fmt: skip
_TONEMAP_LABELS = {"gamma": "thesis equation", "reinhard": "Reinhard", "aces": "ACES (fitted)",
                   "agx": "AgX-like", "ev": "false colour (EV stops)"}  # fmt: skip


def draw_ui(state: AppState) -> None:
    """The whole UI for one frame (call between ``imgui.new_frame()`` and ``imgui.render()``)."""
    if not hasattr(state, "ui_rects"):
        state.ui_rects = {}
    draw_menu_bar(state)
    draw_panel(state)
    draw_rectify_window(state)
    draw_dialog(state)
    draw_shortcuts(state)
    diagnostics.draw(state)  # Tools > Exposure diagnostics


def draw_shortcuts(state: AppState) -> None:
    """The H overlay: every shortcut of the window, top right, over the view (no input taken)."""
    if not state.show_shortcuts:
        return
    viewport = imgui.get_main_viewport()
    imgui.set_next_window_pos(imgui.ImVec2(viewport.pos.x + viewport.size.x - 12, viewport.pos.y + 32),
                              imgui.Cond_.always, imgui.ImVec2(1.0, 0.0))  # fmt: skip
    imgui.set_next_window_bg_alpha(0.85)
    w = imgui.WindowFlags_
    flags = (w.no_decoration | w.always_auto_resize | w.no_inputs | w.no_focus_on_appearing | w.no_nav
             | w.no_saved_settings)  # fmt: skip
    imgui.begin("Shortcuts###relightviewer-shortcuts", None, flags)
    imgui.text("Shortcuts (H to hide)")
    imgui.separator()
    if imgui.begin_table("##shortcuts", 2):
        for keys, action in SHORTCUTS:
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text_colored(_INFO, keys)
            imgui.table_next_column()
            imgui.text(action)
        imgui.end_table()
    _record_window(state, "shortcuts")
    imgui.end()


def draw_menu_bar(state: AppState) -> None:
    if not imgui.begin_main_menu_bar():
        return
    if imgui.begin_menu("File"):
        for kind, label in (("open_probe", "Open probe..."), ("open_model", "Open model..."),
                            ("open_texture", "Open texture...")):  # fmt: skip
            if imgui.menu_item(label, "", False)[0]:
                state.open_dialog(kind)
        if imgui.menu_item("Save scene as...", "", False, bool(state.materials.parts()))[0]:
            state.open_dialog("save_scene")
        imgui.set_item_tooltip("scene.json folder with the per-part materials, textures and probes")
        imgui.separator()
        if imgui.menu_item("Screenshot", "F12", False)[0]:
            _guard(state, state.screenshots.request)
        if imgui.menu_item("Screenshot as...", "", False)[0]:
            state.open_dialog("screenshot")
        imgui.separator()
        if imgui.menu_item("Quit", "Ctrl+Q", False)[0]:
            state.ask_quit()
        imgui.end_menu()
    if imgui.begin_menu("Tools"):
        availability = state.tools.availability()
        for tool in tools.TOOLS:
            ok, reason = availability[tool.key]
            if imgui.menu_item(tool.label + "...", "", False, ok)[0]:
                state.open_dialog("tool:" + tool.key)
            if reason:
                imgui.set_item_tooltip(reason)
            elif tool.description:
                imgui.set_item_tooltip(tool.description)
        if imgui.menu_item("Rectify wall photo...", "", False)[0]:
            state.open_dialog("rectify")
        imgui.set_item_tooltip("pick a wall's four corners in a photo or the reflectance map and map it to a "
                               "fronto-parallel wall texture (four-point homography)")  # fmt: skip
        imgui.separator()
        diagnostics.draw_menu_item(state)
        imgui.end_menu()
    state.ui_rects["menu_bar_height"] = (0.0, 0.0, 0.0, imgui.get_frame_height())
    imgui.end_main_menu_bar()


def draw_panel(state: AppState) -> None:
    s = state.settings
    viewport = imgui.get_main_viewport()
    top = viewport.pos.y + imgui.get_frame_height()  # below the main menu bar
    imgui.set_next_window_pos(imgui.ImVec2(viewport.pos.x + 8, top + 8), imgui.Cond_.first_use_ever)
    imgui.set_next_window_size(imgui.ImVec2(PANEL_WIDTH, 0), imgui.Cond_.first_use_ever)
    # never taller than the window: a short window scrolls the panel (wheel over it) instead of
    # putting its last controls out of reach
    imgui.set_next_window_size_constraints(imgui.ImVec2(0, 0),
                                           imgui.ImVec2(1e9, max(viewport.size.y - (top - viewport.pos.y) - 16, 100)))
    imgui.begin("Relight", None, imgui.WindowFlags_.always_auto_resize)
    imgui.push_item_width(170)

    imgui.separator_text("Tone mapping")
    # a drag, not a slider over the whole ±20 stops (0.25 stop per pixel): EXPOSURE_DRAG_SPEED
    # stops per pixel, Shift x10, Alt x0.1, double-click or Ctrl+click to type a value
    changed, value = imgui.drag_float("exposure (stops)", s.exposure, EXPOSURE_DRAG_SPEED, *EXPOSURE_RANGE,
                                      "%+.2f", imgui.SliderFlags_.always_clamp)  # fmt: skip
    _record(state, "exposure")
    imgui.set_item_tooltip(f"drag: {EXPOSURE_DRAG_SPEED * 100:g} stops per 100 px (Shift: x10, Alt: x0.1); "
                           "double-click to type")
    if changed:
        _guard(state, state.set_exposure, value)
    imgui.same_line()
    if imgui.small_button("auto"):
        state.request_auto_exposure()
    _record(state, "auto_exposure", framed=False)
    imgui.set_item_tooltip("exposure from this frame: its log-average luminance to mid-grey 0.18 "
                           "(Reinhard's key value; the brightest 1 % left out)")
    # always one line (the controls below stay put): what automatic exposure metered on
    imgui.text_colored(_DIM, state.auto_exposure_info or "manual exposure ('auto' meters on the model)")
    changed, value = imgui.slider_float("gamma", s.gamma, *GAMMA_RANGE, "%.2f",
                                        imgui.SliderFlags_.logarithmic)  # fmt: skip
    _record(state, "gamma")
    if changed:
        _guard(state, state.set_gamma, value)
    changed, value = _combo("tone mapper", s.tonemap, TONEMAPS, _TONEMAP_LABELS)
    if changed:
        _guard(state, state.set_tonemap, value)

    imgui.separator_text("Light")
    draw_probe_switch(state)
    changed, value = imgui.slider_float("env. rotation", s.env_yaw, -180.0, 180.0, "%.0f deg")
    _record(state, "env_rotation")
    if changed:
        _guard(state, state.set_env_rotation, value)
    changed, value = imgui.checkbox("show environment", s.show_background)
    if changed:
        _guard(state, state.set_show_background, value)
    draw_sun_shadows(state)
    draw_background_controls(state)
    draw_lighting_mix(state)

    imgui.separator_text("Surfaces")
    changed, value = _combo("wall", s.wall_mode, WALL_MODES, _WALL_LABELS)
    _record(state, "wall")
    if changed:
        _guard(state, state.set_wall_mode, value)
    changed, value = _combo("material", s.material_override, MATERIAL_OVERRIDES, {None: "per part (scene)"})
    if changed:
        _guard(state, state.set_material, value)
    changed, value = _combo("shading", s.shading, SHADINGS,
                            {"physical": "energy-conserving", "thesis": "thesis (additive)"})  # fmt: skip
    if changed:
        _guard(state, state.set_shading, value)
    draw_parts(state)

    imgui.separator_text("Camera")
    if imgui.button("reset camera"):
        state.reset_camera()
    _record(state, "reset_camera", framed=False)
    for k, name in enumerate(CAMERA_PRESETS, 1):
        imgui.same_line()
        if imgui.small_button(name):
            state.camera_preset(name)
        _record(state, f"camera_{name}", framed=False)
        imgui.set_item_tooltip(f"key {k}")
    imgui.text_colored(_DIM, f"az {state.camera.azimuth:.0f}  el {state.camera.elevation:.0f}  "
                             f"d {state.camera.distance:.1f}")  # fmt: skip
    imgui.same_line()
    fms = state.frame_ms
    imgui.text_colored(_DIM, f"  frame {fms:.1f} ms ({1000 / max(fms, 1e-3):.0f} fps)" if fms is not None
                       else "  frame - ms")  # fmt: skip
    imgui.set_item_tooltip("median time of the last 60 frames in the viewer's frame loop (UI, scene, readback)")
    imgui.text_colored(_DIM, "drag: orbit  right: pan  wheel: zoom  H: keys")

    imgui.separator_text("Under the cursor (linear HDR)")
    # always two lines: the controls below never move when the pointer enters the view
    if state.readout is not None and state.cursor is not None:
        r, g, b = state.readout
        lum = 0.2126 * r + 0.7152 * g + 0.0722 * b
        imgui.text(f"({state.cursor[0]:.0f}, {state.cursor[1]:.0f})  RGB {r:.4g} {g:.4g} {b:.4g}")
        imgui.text(f"luminance {lum:.4g}")
    else:
        imgui.text_colored(_DIM, "(cursor not over the view)")
        imgui.text_colored(_DIM, "luminance -")

    imgui.separator_text("Screenshot")
    changed, text = imgui.input_text_with_hint("folder", "(the current folder)", state.screenshots.folder)
    _record(state, "screenshot_folder")
    imgui.set_item_tooltip("where a file name without a folder is saved (empty: the current folder); "
                           "remembered between sessions")
    if changed:
        state.screenshots.folder = text
    changed, text = imgui.input_text("file", state.screenshots.path)
    if changed:
        state.screenshots.path = text
    changed, value = imgui.checkbox("also EXR of the linear HDR frame", state.screenshots.exr)
    if changed:
        state.screenshots.exr = value
    if imgui.button("save screenshot"):
        _guard(state, state.screenshots.request)
    _record(state, "screenshot", framed=False)

    imgui.pop_item_width()
    imgui.end()
    draw_activity(state)


def draw_activity(state: AppState) -> None:
    """Jobs (progress, cancel) and messages in their own window at the bottom right of the view:
    always in sight whatever the panel's scroll, and nothing in the panel moves when they come
    and go."""
    if not state.jobs and not state.messages:
        return
    viewport = imgui.get_main_viewport()
    imgui.set_next_window_pos(imgui.ImVec2(viewport.pos.x + viewport.size.x - 8, viewport.pos.y + viewport.size.y - 8),
                              imgui.Cond_.always, imgui.ImVec2(1.0, 1.0))  # fmt: skip
    imgui.set_next_window_size_constraints(imgui.ImVec2(0, 0), imgui.ImVec2(PANEL_WIDTH + 80, viewport.size.y * 0.5))
    flags = (imgui.WindowFlags_.always_auto_resize | imgui.WindowFlags_.no_saved_settings | imgui.WindowFlags_.no_move
             | imgui.WindowFlags_.no_focus_on_appearing)  # a job starting never takes the panel's focus
    imgui.begin("Activity###relightviewer-activity", None, flags)
    draw_jobs(state)
    _draw_messages(state)
    _record_window(state, "activity")
    imgui.end()


_TYPE_LABELS = {"diffuse": "diffuse (paint)", "glass": "glass (Fresnel)", "mirror": "mirror (polished)",
                "glossy": "glossy (metal)"}  # fmt: skip
_PARAM_LABELS = {"albedo": "albedo", "f0": "f0 (reflectance)", "tint": "tint", "ior": "ior", "roughness": "roughness"}


def draw_parts(state: AppState) -> None:
    """Per-part materials: choose a part, its material type, a preset or each parameter."""
    parts = state.materials.parts()
    if not parts:
        return
    if not imgui.collapsing_header("Per-part materials"):
        _record(state, "parts_header", framed=False)
        return
    _record(state, "parts_header", framed=False)
    i = min(state.materials.selected_part, len(parts) - 1)
    labels = [f"{name} ({m.type}){' *' if state.materials.part_edited(k) else ''}" for k, (name, m) in enumerate(parts)]
    changed, index = imgui.combo("part", i, labels)
    _record(state, "part")
    if changed:
        _guard(state, state.materials.select_part, index)
        i = state.materials.selected_part
    material = parts[i][1]
    if state.settings.material_override is not None:
        imgui.text_colored(_DIM, "the material override above hides these")
    kinds = list(MATERIAL_PARAMS)
    changed, kind = _combo("type", material.type, kinds, _TYPE_LABELS)
    _record(state, "part_type")
    if changed:
        _guard(state, state.materials.set_part_type, i, kind)
    names = ["(choose a preset)", *MATERIAL_PRESETS]
    changed, k = imgui.combo("preset", 0, names)
    _record(state, "part_preset")
    if changed and k > 0:
        _guard(state, state.materials.apply_preset, i, names[k])
    for param in MATERIAL_PARAMS[material.type]:
        lo, hi = MATERIAL_PARAM_RANGES[param]
        value = getattr(material, param)
        if isinstance(value, tuple):
            changed, col = imgui.color_edit3(_PARAM_LABELS[param], list(value), imgui.ColorEditFlags_.float)
            new = tuple(col)
        else:
            changed, new = imgui.slider_float(_PARAM_LABELS[param], float(value), lo, hi, "%.2f")
        _record(state, f"part_{param}")
        if changed:
            _guard(state, state.materials.set_part_param, i, param, new)
    imgui.begin_disabled(not state.materials.part_edited(i))
    if imgui.small_button("reset part"):
        _guard(state, state.materials.reset_part_material, i)
    imgui.end_disabled()


def draw_jobs(state: AppState) -> None:
    jobs = state.jobs
    if not jobs:
        return
    imgui.separator_text("Jobs")
    for i, job in enumerate(jobs):
        fraction, message = job.snapshot()
        imgui.text(job.name)
        imgui.progress_bar(fraction, imgui.ImVec2(220, 0), f"{100 * fraction:.0f}% {message[:28]}")
        imgui.same_line()
        imgui.begin_disabled(job.cancel_requested)
        if imgui.button(f"cancel##job{i}"):
            job.cancel()
        _record(state, f"cancel_job{i}", framed=False)
        imgui.end_disabled()


def _draw_messages(state: AppState) -> None:
    if not state.messages:
        return
    imgui.separator_text("Messages")
    imgui.push_text_wrap_pos(imgui.get_cursor_pos_x() + PANEL_WIDTH - 20)
    for m in list(state.messages)[-5:]:
        imgui.text_colored(_ERROR if m.level == "error" else _INFO, m.text)
    imgui.pop_text_wrap_pos()
    if imgui.small_button("clear messages"):
        state.messages.clear()


_CORNER_LABELS = ("TL", "TR", "BR", "BL")
_LOAD_AS = ("reflectance", "texture", "radiance", "none")
_LOAD_AS_LABELS = {"reflectance": "wall reflectance map", "texture": "wall hand-made texture",
                   "radiance": "wall radiance map", "none": "nothing (only save it)"}  # fmt: skip


def _col(r: float, g: float, b: float, a: float = 1.0) -> int:
    return imgui.get_color_u32(imgui.ImVec4(r, g, b, a))


def draw_rectify_window(state: AppState) -> None:
    """The *Rectify wall photo* window: the image (zoom: wheel, pan: right/middle drag), its
    four corners placed by clicks in the order top-left, top-right, bottom-right, bottom-left
    and dragged to adjust, the quadrilateral drawn over it, and the size / target / Rectify."""
    p = state.picker
    if p is None:
        return
    viewport = imgui.get_main_viewport()
    imgui.set_next_window_pos(imgui.ImVec2(viewport.pos.x + PANEL_WIDTH + 24, viewport.pos.y + 30),
                              imgui.Cond_.first_use_ever)  # fmt: skip
    imgui.set_next_window_size(imgui.ImVec2(min(760.0, viewport.size.x - PANEL_WIDTH - 32),
                                            min(640.0, viewport.size.y - 40)), imgui.Cond_.first_use_ever)  # fmt: skip
    # the wheel zooms the image: it must never scroll this window instead
    expanded, keep = imgui.begin(f"Rectify wall photo: {p.name}###rectify-window", True,
                                 imgui.WindowFlags_.no_scroll_with_mouse)  # fmt: skip
    if not keep:
        state.rectify_window.close()
        imgui.end()
        return
    if not expanded:
        imgui.end()
        return
    _record(state, "rectify_window", framed=False)
    problem = p.problem()
    imgui.text_colored(_INFO if problem is None else _DIM,
                       problem or "drag a corner to adjust it; Rectify when the quad fits the wall")  # fmt: skip
    imgui.text_colored(_DIM, f"{p.width}x{p.height} px   zoom {p.zoom:.3g}   "
                             "wheel: zoom  right/middle drag: pan")  # fmt: skip
    for label, key, action in (("fit", "rectify_fit", p.fit), ("1:1", "rectify_1to1", None),
                               ("undo corner", "rectify_undo", p.undo), ("reset corners", "rectify_reset", p.reset)):
        if imgui.small_button(label):
            if action is None:
                cx, cy = p.origin[0] + p.canvas[0] / 2, p.origin[1] + p.canvas[1] / 2
                p.zoom_at(cx, cy, 1.0 / p.zoom)
            else:
                action()
        _record(state, key, framed=False)
        imgui.same_line()
    imgui.new_line()

    avail = imgui.get_content_region_avail()
    # rows below the canvas: size, (encoding), load as, save as, --rectify text, buttons
    rows = 5 + (0 if p.hdr else 1)
    below = rows * imgui.get_frame_height_with_spacing() + imgui.get_style().item_spacing.y
    size = imgui.ImVec2(max(avail.x, 64.0), max(avail.y - below, 64.0))
    flags = imgui.WindowFlags_.no_scrollbar | imgui.WindowFlags_.no_scroll_with_mouse | imgui.WindowFlags_.no_move
    imgui.begin_child("##rectify-canvas", size, imgui.ChildFlags_.borders, flags)
    origin = imgui.get_cursor_screen_pos()
    inner = imgui.get_content_region_avail()
    p.set_canvas((origin.x, origin.y), (inner.x, inner.y))
    if p.needs_fit:
        p.fit()
        p.needs_fit = False
    buttons = (imgui.ButtonFlags_.mouse_button_left | imgui.ButtonFlags_.mouse_button_right
               | imgui.ButtonFlags_.mouse_button_middle)  # fmt: skip
    imgui.invisible_button("##rectify-input", imgui.ImVec2(max(inner.x, 1.0), max(inner.y, 1.0)), buttons)
    _record(state, "rectify_canvas", framed=False)
    hovered, active = imgui.is_item_hovered(), imgui.is_item_active()
    io = imgui.get_io()
    mx, my = io.mouse_pos.x, io.mouse_pos.y
    if hovered and imgui.is_mouse_clicked(0):
        p.press(mx, my)
    if p.dragging is not None:
        if imgui.is_mouse_down(0):
            p.drag_to(mx, my)
        else:
            p.release()
    if active and (imgui.is_mouse_down(1) or imgui.is_mouse_down(2)):
        p.pan_by(io.mouse_delta.x, io.mouse_delta.y)
    if hovered and io.mouse_wheel != 0.0:
        p.zoom_at(mx, my, 1.25**io.mouse_wheel)

    x0, y0 = p.image_to_screen(0.0, 0.0)
    if p.texture_id:
        imgui.set_cursor_screen_pos(imgui.ImVec2(float(x0), float(y0)))
        imgui.image(imgui.ImTextureRef(p.texture_id), imgui.ImVec2(p.zoom * p.width, p.zoom * p.height))
    else:
        imgui.text_colored(_DIM, "(uploading the image ...)")
    dl = imgui.get_window_draw_list()
    x1, y1 = p.image_to_screen(p.width, p.height)
    dl.add_rect(imgui.ImVec2(float(x0), float(y0)), imgui.ImVec2(float(x1), float(y1)), _col(0.5, 0.5, 0.5, 0.8))
    pts = [imgui.ImVec2(*map(float, p.image_to_screen(x, y))) for x, y in p.corners]
    quad = _col(1.0, 0.85, 0.1) if problem is None else _col(1.0, 0.35, 0.3)
    if len(pts) >= 2:
        dl.add_polyline(pts, quad, 2.0, imgui.ImDrawFlags_.closed if p.complete else 0)
    if not p.complete and pts and hovered and p.dragging is None:  # rubber band to the pointer
        dl.add_line(pts[-1], imgui.ImVec2(mx, my), _col(1.0, 0.85, 0.1, 0.5), 1.0)
    for i, pt in enumerate(pts):
        grabbed = p.dragging == i
        dl.add_circle_filled(pt, 6.0 if grabbed else 4.5, _col(0.2, 0.9, 1.0) if grabbed else quad)
        dl.add_text(imgui.ImVec2(pt.x + 7, pt.y - 18), _col(1.0, 1.0, 1.0), _CORNER_LABELS[i])
    imgui.end_child()

    imgui.push_item_width(200)
    auto = p.size is None
    changed, auto_new = imgui.checkbox("automatic size", auto)
    imgui.set_item_tooltip("the quadrilateral's mean edge lengths (no up- or down-sampling on average)")
    shown = (p.output_size() if p.complete else (512, 512)) if auto_new else p.size
    if changed and not auto_new:
        _guard(state, p.set_size, *shown)
    elif changed:
        p.set_size(None)
    imgui.same_line()
    imgui.begin_disabled(auto_new)
    changed, wh = imgui.input_int2("texture size (W x H)", list(shown))
    imgui.end_disabled()
    _record(state, "rectify_size")
    if changed and not auto_new:
        _guard(state, p.set_size, max(int(wh[0]), 1), max(int(wh[1]), 1))
    if not p.hdr:
        changed, value = _combo("photo encoding", p.encoding, ("srgb", "none"),
                                {"srgb": "sRGB (decoded to linear)", "none": "linear codes / 255"})  # fmt: skip
        imgui.set_item_tooltip("how the LDR codes become the linear texture (sRGB: as File > Open texture does)")
        if changed:
            p.encoding = value
    changed, value = _combo("load as", p.load_as, _LOAD_AS, _LOAD_AS_LABELS)
    _record(state, "rectify_load_as")
    if changed:
        p.load_as = value
    changed, text = imgui.input_text("save as (optional)", p.save_path)
    imgui.set_item_tooltip("also write the texture to this file (.exr keeps it linear); empty: only load it")
    if changed:
        p.save_path = text
    imgui.pop_item_width()
    # the line is always there (a placeholder before the fourth corner): the buttons below
    # never drop under the pointer when it fills in
    imgui.text_colored(_DIM, f"--rectify {p.corners_text()}" if p.complete else
                       "--rectify (the four corners, once clicked)")  # fmt: skip
    imgui.begin_disabled(problem is not None)
    if imgui.button("Rectify"):
        _guard(state, state.rectify_window.rectify)
    _record(state, "rectify_run", framed=False)
    imgui.same_line()
    if imgui.button("Use in Compute reflectance map..."):
        _guard(state, state.rectify_window.to_reflectance_tool)
    imgui.set_item_tooltip("open the reflectance tool with these corners and size filled in")
    imgui.end_disabled()
    imgui.same_line()
    if imgui.button("Close"):
        state.rectify_window.close()
    imgui.end()


_POPUP_ID = "Dialog###relightviewer-dialog"


def draw_dialog(state: AppState) -> None:
    """The open File/Tools dialog, as a modal popup with text path inputs."""
    dialog = state.dialog
    if dialog is None:
        # Closed by the state (a key, a script, a submit): close the ImGui modal too, or it would
        # keep blocking input to the other windows.
        if imgui.is_popup_open(_POPUP_ID):
            opened, _ = imgui.begin_popup_modal(_POPUP_ID, None, imgui.WindowFlags_.always_auto_resize)
            if opened:
                imgui.close_current_popup()
                imgui.end_popup()
        return
    popup_id = f"{dialog.title}###relightviewer-dialog"  # same ID as _POPUP_ID, shown title varies
    if not imgui.is_popup_open(popup_id):
        imgui.open_popup(popup_id)
    viewport = imgui.get_main_viewport()
    # centred when it opens, then left where it is: an error line grows it downwards instead of
    # re-centring it (which moved its buttons under the pointer)
    imgui.set_next_window_pos(viewport.get_center(), imgui.Cond_.appearing, imgui.ImVec2(0.5, 0.5))
    opened, keep = imgui.begin_popup_modal(popup_id, True, imgui.WindowFlags_.always_auto_resize)
    if not opened:
        if keep is False:
            state.close_dialog()
        return
    if keep is False:
        state.close_dialog()
        imgui.close_current_popup()
        imgui.end_popup()
        return
    f = dialog.fields
    imgui.push_item_width(420)
    if dialog.kind in ("open_probe", "open_model", "open_texture"):
        what = {"open_probe": "probe (.hdr/.exr, any layout)", "open_model": "model (OBJ/glTF/PLY or scene folder)",
                "open_texture": "image (PNG/JPEG sRGB, or linear .hdr/.exr)"}[dialog.kind]  # fmt: skip
        imgui.text(f"Path of the {what}:")
        _path_field(state, dialog, "##path", "path", "open")  # a scene folder: its scene.json
        if dialog.kind == "open_texture":
            _, f["slot"] = _combo("replaces", f.get("slot", "texture"), TEXTURE_SLOTS)
    elif dialog.kind == "screenshot":
        _path_field(state, dialog, "PNG file", "path", "save")
        _, f["exr"] = imgui.checkbox("also an EXR of the linear HDR frame", bool(f["exr"]))
        _record(state, "dialog_check", framed=False)
    elif dialog.kind == "save_scene":
        imgui.text("Folder to write scene.json, meshes, textures and probes into (a new folder):")
        _path_field(state, dialog, "##path", "path", "folder")
        _, f["overwrite"] = imgui.checkbox("replace a scene saved there before", bool(f.get("overwrite", False)))
        imgui.text_colored(_DIM, "The shipped default scene is never overwritten; reopen with File > Open model.")
    elif dialog.kind == "rectify":
        sources = ["file", "reflectance map"] if state.rectify_window.last_reflectance is not None else ["file"]
        _, f["source"] = _combo("rectify", f.get("source", "file"), sources,
                                {"file": "a photo or map file", "reflectance map": "the computed reflectance map"})
        if f["source"] == "file":
            imgui.text("Photo (PNG/JPEG, shown as it is) or radiance/reflectance map (.hdr/.exr):")
            _path_field(state, dialog, "##path", "path", "open")
    elif dialog.kind == "quit":
        imgui.text("The scene has unsaved changes that quitting loses:")
        for change in f.get("changes", []):
            imgui.bullet_text(change)
        imgui.text_colored(_DIM, "Save scene as keeps the materials and the scene's own probes.\n"
                                 "Ctrl+Q again quits; Esc or Cancel goes back.")
    elif dialog.kind.startswith("tool:"):
        tool = tools.get_tool(dialog.kind.split(":", 1)[1])
        if tool.description:
            # a fixed wrap width: wrapping at the window's width would feed back into auto-resize
            imgui.push_text_wrap_pos(imgui.get_cursor_pos_x() + 560)
            imgui.text(tool.description)
            imgui.pop_text_wrap_pos()
        for fld in tool.fields:
            if fld.kind == "choice":
                _, f[fld.name] = _combo(fld.label, f[fld.name], fld.choices)
            elif fld.kind in ("path", "output"):
                _path_field(state, dialog, fld.label, fld.name, "open" if fld.kind == "path" else "save",
                            recent=False)  # fmt: skip
            else:
                _text_field(dialog, fld.label, fld.name)
            if fld.help:
                imgui.set_item_tooltip(fld.help)
        if tool.key == "merge":
            diagnostics.draw_response_curve(state)  # the curve the last merge recovered
    imgui.pop_item_width()
    dialog.focus_pending = False  # a dialog without a text field (quit) has nothing to focus
    if dialog.error:
        imgui.push_text_wrap_pos(imgui.get_cursor_pos_x() + 520)
        imgui.text_colored(_ERROR, dialog.error)
        imgui.pop_text_wrap_pos()
    ok_label = "Run" if dialog.kind.startswith("tool:") else (
        "Save" if dialog.kind in ("screenshot", "save_scene") else "Quit" if dialog.kind == "quit" else "Open")
    if imgui.button(ok_label) and state.submit_dialog():
        imgui.close_current_popup()
    _record(state, "dialog_ok", framed=False)
    imgui.same_line()
    if dialog.kind == "quit":
        if imgui.button("Save scene as..."):
            state.close_dialog()
            state.open_dialog("save_scene")
        imgui.same_line()
    if imgui.button("Cancel"):
        state.close_dialog()
        imgui.close_current_popup()
    _record(state, "dialog_cancel", framed=False)
    _record_window(state, "dialog")
    imgui.end_popup()


def _text_field(dialog, label: str, field: str) -> None:
    """A text field of the dialog; the first one drawn takes the keyboard focus when the dialog opens."""
    flags = 0
    first = dialog.focus_pending
    if first:
        imgui.set_keyboard_focus_here()
        dialog.focus_pending = False
        dialog.focus_field = field
        flags = imgui.InputTextFlags_.auto_select_all  # typing replaces a suggested name
    _, dialog.fields[field] = imgui.input_text(label, str(dialog.fields[field]), flags)
    if dialog.focus_field == field and not dialog.field_active and imgui.is_item_active():
        dialog.field_active = True  # from now on typed characters go to ImGui directly
        io = imgui.get_io()
        for ch in dialog.typeahead:  # typed while the dialog appeared: into the field, next frame
            io.add_input_character(ord(ch))
        dialog.typeahead = ""


def input_character(state: AppState, code: int) -> None:
    """A typed character (the window's text event): to ImGui, or — while a dialog that just opened
    has not yet given its first field the keyboard — kept for that field (:func:`_text_field`)."""
    dialog = state.dialog
    if dialog is not None and dialog.kind != "quit" and not dialog.field_active:
        dialog.typeahead += chr(code)
        return
    imgui.get_io().add_input_character(code)


def _path_field(state: AppState, dialog, label: str, field: str, mode: str, recent: bool = True) -> None:
    """A path: typed, or chosen with the desktop's file dialog (*Browse...*, disabled with the reason
    where there is none), or picked from the recent files of this dialog kind."""
    _text_field(dialog, label, field)
    _record(state, f"dialog_{field}")
    imgui.same_line()
    imgui.begin_disabled(not state.dialogs.native)
    if imgui.small_button(f"Browse...##{field}"):
        _guard(state, state.browse, field, "folder" if mode == "folder" else "save" if mode == "save" else "open")
    imgui.end_disabled()
    if not state.dialogs.native:
        imgui.set_item_tooltip("no file dialog on this desktop (install zenity or kdialog): type the path")
    if recent:
        items = state.dialogs.recent.get(dialog.kind)
        if items:
            names = ["(recent files)", *items]
            changed, k = imgui.combo(f"recent##{field}", 0, names)
            _record(state, "dialog_recent")
            if changed and k > 0:
                dialog.fields[field] = names[k]
                dialog.error = None


def _record_window(state: AppState, key: str) -> None:
    pos, size = imgui.get_window_pos(), imgui.get_window_size()
    state.ui_rects[key] = (pos.x, pos.y, pos.x + size.x, pos.y + size.y)
