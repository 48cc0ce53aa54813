"""Viewer frame costs with the panel, offscreen on EGL (no window), at 1920×1080 by default.

What a frame of the viewer costs in its states — idle (nothing changed), an exposure change
(a uniform update: only the tone-mapping pass runs again), a camera change (the HDR pass runs
again), a part's material, a probe-blend weight step (GPU mix, against round 2's CPU blend and
upload), camera moves and time-of-day steps with sun shadows on and off — with the ImGui panel
built and drawn by the project's renderer, plus the UI alone; and the CPU cost of a
time-of-day step (now uniforms, against round 2's worker step that converted a probe), of auto
exposure, and of the blend's irradiance by linearity against recomputing it; and the
Rectify-wall-photo window (issue 6) on a 24-megapixel photo: what runs in workers (preview,
rectification) and what a frame with the window open costs.
The peer is the thesis's approach to an exposure change: tone-mapping the HDR frame again in
software (numpy, the same equation, :func:`relightviewer.render.tonemap.tonemap_reference`).

Since issue 13 the viewer's lighting is one GL-free
:class:`~relightviewer.lighting.session.LightingSession` (``backend.lighting``), driven by the
panel's :class:`~relightviewer.gui.lighting_controls.LightingControls` (``state.lighting``); the
backend's CPU fallbacks are gone, so the round-2 peers are rebuilt here from the same public
pieces they used: the CPU blend is ``blend_probes`` + ``blend_irradiance`` of the session's
probes (``lighting.cpu_probe``) added as a probe (``state.lighting.add_prepared``, uploaded by
the next frame); the round-2 time-of-day step is ``day.at(hour).probe_with_sun()`` prepared as
a probe (``lighting.prepare_probe``: cube + SH, and the finite scan every probe now gets).  The
main-thread time-of-day step is ``lighting.set_hour`` (before: ``backend.show_hour`` =
``TimeOfDay.at`` + ``SceneRenderer.set_lighting``); the per-frame ``lighting.resolve()`` it
leads to is timed in a row of its own.  No row of this script compared a renderer switch, so
none was dropped.

Run:  .venv/bin/python benchmarks/bench_gui.py [--size 1920x1080] [--frames 20]
Prints markdown tables (copy into benchmarks/gui.md).

Start-up (issue 15, item 5; needs a display — under Xvfb:
``xvfb-run -a -s "-screen 0 1600x1000x24" .venv/bin/python benchmarks/bench_gui.py --startup 5``):
launches ``relightviewer view`` N times as a user would (a fresh interpreter each time) with a
script that waits for the jobs, opens a 1024x512 probe and waits again, and reads the viewer's
start-up marks (``ViewerApp.startup``, wall clock): the window shown, the first frame drawn (the
default scene is lit from its first frame: its probe loads with the scene), the first frame with
no job left (the sun split done), and the 1k probe's load job — against the goals "default scene
lit within 3 s of launch" and "a 1k probe lit within 0.5 s of opening".
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", default="1920x1080")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--startup", type=int, default=0, metavar="N",
                        help="instead: launch the viewer window N times and time its start-up (needs a display)")
    args = parser.parse_args()
    if args.startup:
        _bench_startup(args.startup)
        return
    width, height = (int(v) for v in args.size.lower().split("x"))

    import moderngl
    from imgui_bundle import imgui

    from relightviewer.gui import panels
    from relightviewer.gui.backend import RendererBackend
    from relightviewer.gui.imgui_renderer import ImGuiRenderer
    from relightviewer.gui.state import AppState
    from relightviewer.lighting import blend_irradiance, blend_probes
    from relightviewer.lighting.session import PreparedProbe
    from relightviewer.render.tonemap import tonemap_reference

    ctx = moderngl.create_context(standalone=True, backend="egl")
    target = ctx.simple_framebuffer((width, height))
    t0 = time.perf_counter()
    backend = RendererBackend(ctx)
    load_s = time.perf_counter() - t0
    state = AppState(backend, camera=backend.framed_camera())
    state.set_view_size(width, height)
    imgui.create_context()
    imgui.get_io().set_ini_filename(None)
    ui = ImGuiRenderer(ctx)
    io = imgui.get_io()
    io.display_size = imgui.ImVec2(width, height)
    io.delta_time = 1 / 60
    io.add_mouse_pos_event(width * 0.6, height * 0.5)

    def frame(scene: bool = True, draw_ui: bool = True) -> None:
        state.poll()
        imgui.new_frame()
        if draw_ui:
            panels.draw_ui(state)
        imgui.render()
        target.use()
        if scene:
            backend.render(state.camera, state.settings, width, height, target)
            backend.hdr_at(width * 0.6, height * 0.5)
        ui.render(imgui.get_draw_data())
        ctx.finish()

    def timed(setup, n: int, **kw) -> tuple[float, float]:
        """Median wall ms of a frame, and median CPU ms of ``setup`` (the state change)."""
        walls, cpus = [], []
        for i in range(n):
            a = time.perf_counter()
            setup(i)
            b = time.perf_counter()
            frame(**kw)
            walls.append(time.perf_counter() - a)
            cpus.append(b - a)
        return 1000 * statistics.median(walls), 1000 * statistics.median(cpus)

    for _ in range(5):  # warm up: shader variants, font atlas, first HDR pass
        frame()
    n = args.frames
    rows = []
    rows.append(("idle (nothing changed)", *timed(lambda i: None, n)))
    rows.append(("exposure change (uniform)", *timed(lambda i: state.set_exposure(-2 + 0.1 * (i % 40)), n)))
    rows.append(("gamma change (uniform)", *timed(lambda i: state.set_gamma(1.8 + 0.05 * (i % 20)), n)))

    def orbit(i):
        state.mouse_press("left")
        state.mouse_drag(3, 0)
        state.mouse_release("left")

    rows.append(("camera orbit (HDR pass)", *timed(orbit, n)))
    rows.append(("UI only (no scene)", *timed(lambda i: None, n, scene=False)))
    rows.append(("scene only (no panel), exposure change",
                 *timed(lambda i: state.set_exposure(-2 + 0.1 * (i % 40)), n, draw_ui=False)))  # fmt: skip

    # issue 9 in the panel: a part's material, a probe-blend weight step, a time-of-day step
    lighting, session = state.lighting, backend.lighting
    parts = [n for n, _ in state.materials.parts()]
    k = parts.index("windows") if "windows" in parts else 0
    rows.append(("part material change (HDR pass)",
                 *timed(lambda i: state.materials.set_part_param(k, "albedo", 0.5 + 0.01 * (i % 40)), n)))  # fmt: skip
    sources = [p for p in state.probes if p in backend.scene.probe_names()]
    a, b = "noon" if "noon" in sources else sources[0], "overcast" if "overcast" in sources else sources[-1]
    lighting.set_blend(a, b, 0.5)
    state.runner.wait_all(60)
    state.poll()
    assert session.blend is not None and session.blend[:2] == (a, b), session.blend
    rows.append((f"probe blend weight step, GPU mix ({a} + {b}: weight + SH uniforms, no upload)",
                 *timed(lambda i: lighting.set_blend(a, b, 0.05 + 0.9 * (i % 20) / 19), n)))  # fmt: skip
    pa0, pb0 = session.cpu_probe(a), session.cpu_probe(b)

    def cpu_blend(i):  # the previous path: blend the cubes on the CPU and upload the result
        w = 0.05 + 0.9 * (i % 20) / 19
        cube = blend_probes(pa0.cube, pb0.cube, w, layout="cube")
        sh = blend_irradiance(pa0.irradiance_sh, pb0.irradiance_sh, w)
        lighting.add_prepared(PreparedProbe("cpu blend", cube, sh))  # selected; uploaded by the frame

    rows.append(("peer: probe blend weight step, CPU cube blend + upload (round 2)", *timed(cpu_blend, n)))

    # sun shadows: the current probe's sun split in a worker, then a shadowed frame
    lighting.select_probe(a)
    for _ in range(3):
        frame()
        state.runner.wait_all(60)
    frame()
    shadows = lighting.sun_available() is True
    if shadows:
        lighting.set_sun_shadows(True)
        frame()
        assert backend.renderer.last_lighting.get("shadows"), backend.renderer.last_lighting
        rows.append(("camera orbit, sun shadows on (HDR pass, shadow map kept)", *timed(orbit, n)))
        rows.append(("exposure change, sun shadows on (uniform)",
                     *timed(lambda i: state.set_exposure(-2 + 0.1 * (i % 40)), n)))  # fmt: skip
        lighting.set_sun_shadows(False)
        frame()

    # time of day: the day uploaded once, then each slider step is set_hour (uniforms)
    noop = lambda fraction, message="": None  # noqa: E731
    t = time.perf_counter()
    lighting.set_hour(12.0)
    state.runner.wait_all(120)
    state.poll()
    # the upload the next frame does (SceneView.render uploads every new environment of the
    # session), done here so that it counts for loading the day, as before issue 13
    backend.renderer.environments.upload(session.environments())
    day_s = time.perf_counter() - t
    day = session.day
    assert day is not None and session.current == "time of day", session.current
    span = (day.day.start, day.day.end)
    hours = [span[0] + (span[1] - span[0]) * ((i * 7) % 20 + 0.5) / 20 for i in range(n)]
    uploads = backend.renderer.stats.get("probe_uploads", 0)
    rows.append(("time-of-day step, shadows off (set_hour: uniforms)",
                 *timed(lambda i: lighting.set_hour(hours[i]), n)))  # fmt: skip
    if shadows:
        lighting.set_sun_shadows(True)
        frame()
        rows.append(("time-of-day step, sun shadows on (uniforms + shadow map re-rendered)",
                     *timed(lambda i: lighting.set_hour(hours[-1 - i]), n)))  # fmt: skip
        lighting.set_sun_shadows(False)
    tod_uploads = backend.renderer.stats.get("probe_uploads", 0) - uploads
    hour_ms = []
    for i in range(max(3, n // 4)):  # the previous path: a probe per step, in a worker
        t = time.perf_counter()
        session.prepare_probe("tod", day.at(hours[i], clamp=True).probe_with_sun(), "latlong", progress=noop)
        hour_ms.append(1000 * (time.perf_counter() - t))
    show_ms, resolve_ms = [], []
    for i in range(max(3, n // 4)):
        t = time.perf_counter()
        session.set_hour(hours[i])
        show_ms.append(1000 * (time.perf_counter() - t))
        t = time.perf_counter()
        session.resolve(state.settings.sun_shadows, wait_for_sun=False)
        resolve_ms.append(1000 * (time.perf_counter() - t))

    # auto exposure: read the HDR frame back and take the key value
    from relightviewer.exposure import key_value_exposure

    lighting.select_probe(a)
    frame()
    auto_ms = []
    for _ in range(max(3, n // 4)):
        t = time.perf_counter()
        key_value_exposure(backend.read_hdr())
        auto_ms.append(1000 * (time.perf_counter() - t))

    # the blend's irradiance by linearity vs recomputing it from the blended probe
    from relightviewer.lighting.probes import probe_irradiance_sh

    pa, pb = session.cpu_probe(a), session.cpu_probe(b)
    lin, rec = [], []
    for i in range(max(3, n // 4)):
        w = 0.1 + 0.8 * i / max(3, n // 4)
        t = time.perf_counter()
        blend_irradiance(pa.irradiance_sh, pb.irradiance_sh, w)
        lin.append(1000 * (time.perf_counter() - t))
        cube = blend_probes(pa.cube, pb.cube, w, layout="cube")
        t = time.perf_counter()
        probe_irradiance_sh(cube, "cube", session.sh_window)
        rec.append(1000 * (time.perf_counter() - t))

    # the peer: re-tone-mapping the HDR frame in software for each exposure change
    hdr = backend.read_hdr()
    soft = []
    for i in range(max(3, n // 4)):
        a = time.perf_counter()
        tonemap_reference(hdr, exposure=-2 + 0.1 * i, gamma=2.2)
        soft.append(time.perf_counter() - a)
    soft_ms = 1000 * statistics.median(soft)

    renderer_name = ctx.info.get("GL_RENDERER", "?")
    print(f"Viewer frame cost, {width}x{height}, {renderer_name}, {platform.processor() or platform.machine()}, "
          f"median of {n} frames (default scene loaded in {load_s:.2f} s)\n")  # fmt: skip
    print("| frame | wall ms / frame | CPU ms of the state change | software re-tone-map ms ÷ frame ms |")
    print("|---|---:|---:|---:|")
    for name, wall, cpu in rows:
        print(f"| {name} | {wall:.2f} | {cpu:.4f} | {soft_ms / wall:.2f} |")
    print(f"| peer: numpy re-tone-map of the HDR frame (thesis: software) | {soft_ms:.2f} | - | 1.00 |")
    print()
    print(f"ImGui renderer: {ui.stats['created']} texture(s) created, {ui.stats['updated']} updates, "
          f"{ui.stats['draw_calls']} draw calls in total")  # fmt: skip
    print()
    print("Issue 9 lighting steps (CPU, median)\n")
    print("| step | ms | peer ms | peer ÷ step |")
    print("|---|---:|---:|---:|")
    lin_ms, rec_ms = statistics.median(lin), statistics.median(rec)
    print(f"| blend irradiance by linearity (SH blend) vs recomputed from the blended cube | {lin_ms:.4f} | "
          f"{rec_ms:.2f} | {rec_ms / lin_ms:.0f} |")  # fmt: skip
    show, worker = statistics.median(show_ms), statistics.median(hour_ms)
    print(f"| time-of-day step on the main thread (set_hour: at + set_state) vs the round-2 worker step "
          f"(at + paint sun + cube + SH), {len(day.names)} probes | {show:.3f} | {worker:.1f} | "
          f"{worker / show:.0f} |")  # fmt: skip
    print(f"| resolve() of the time-of-day lighting (once per frame drawn) | {statistics.median(resolve_ms):.3f} "
          f"| - | - |")  # fmt: skip
    print(f"| probe uploads during {2 * n if shadows else n} time-of-day steps | {tod_uploads} | - | - |")
    print(f"| loading the day (sun split off {len(day.names)} probes, solar path fit, remainder cubes, upload) | "
          f"{1000 * day_s:.0f} | - | - |")  # fmt: skip
    print(f"| auto exposure: read_hdr + key value ({width}x{height}) | {statistics.median(auto_ms):.1f} | - | - |")
    print()
    _bench_picker(ctx, ui, state, frame, timed, n, width, height)
    ui.shutdown()
    backend.release()


def _bench_picker(ctx, ui, state, frame, timed, n: int, width: int, height: int) -> None:
    """Issue 6 in the viewer: the Rectify-wall-photo window on a 24-megapixel photo."""
    import numpy as np

    from relightviewer.gui.corner_picker import CornerPicker
    from relightviewer.gui.picker_texture import PickerTexture
    from relightviewer.intrinsic.rectify import rectify

    rng = np.random.default_rng(0)
    photo = rng.uniform(0.0, 4.0, size=(4000, 6000, 3)).astype(np.float32)
    picker = CornerPicker(photo, name="24 MP photo", hdr=True)
    t = time.perf_counter()
    picker.make_preview()
    preview_ms = 1000 * (time.perf_counter() - t)
    tex = PickerTexture(ctx, ui)
    t = time.perf_counter()
    tex.sync(picker)
    ctx.finish()
    upload_ms = 1000 * (time.perf_counter() - t)
    base_wall, _ = timed(lambda i: None, n, scene=False)
    state.rectify_window.show(picker)
    frame(scene=False)
    picker.set_corners([400, 300, 5600, 500, 5500, 3700, 500, 3500])
    open_wall, _ = timed(lambda i: tex.sync(state.picker), n, scene=False)
    picker.dragging = 2
    drag_wall, drag_cpu = timed(lambda i: picker.drag_to(*picker.image_to_screen(5500 - i, 3700)), n, scene=False)
    picker.release()
    t = time.perf_counter()
    texture = rectify(photo, picker.corners_array(), (2048, 1536))
    rect_s = time.perf_counter() - t
    state.rectify_window.close()
    tex.release()
    print(f"Issue 6 corner picker (Rectify wall photo window), {picker.width}x{picker.height} HDR photo, "
          f"{width}x{height} UI, median of {n} frames\n")  # fmt: skip
    print("| step | where | ms |")
    print("|---|---|---:|")
    print(f"| preview: box-downsample to {picker.preview.shape[1]}x{picker.preview.shape[0]}, 99th-percentile white, "
          f"gamma | worker (open job) | {preview_ms:.0f} |")  # fmt: skip
    print(f"| preview texture upload + mipmaps (once per image; {tex.uploads} upload) | main thread | "
          f"{upload_ms:.1f} |")  # fmt: skip
    print(f"| frame, UI only, no picker | main thread | {base_wall:.2f} |")
    print(f"| frame, UI only, picker open with the quad drawn | main thread | {open_wall:.2f} |")
    print(f"| frame while dragging a corner (drag_to: {drag_cpu:.4f} ms CPU) | main thread | {drag_wall:.2f} |")
    print(f"| rectify to {texture.shape[1]}x{texture.shape[0]} (adaptive area filter) | worker (rectify job) | "
          f"{1000 * rect_s:.0f} |")  # fmt: skip



def _bench_startup(runs: int) -> None:
    """Launch-to-window, launch-to-first-frame and launch-to-idle of ``relightviewer view``, and the
    load time of a 1k probe opened in it, over ``runs`` fresh processes (median, min, max)."""
    import json
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    import numpy as np

    from relightviewer.imageio import write_image

    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        sys.exit("bench_gui --startup needs a display: run it under xvfb-run -a")
    marks: dict[str, list[float]] = {"window": [], "app": [], "first_frame": [], "idle": [], "probe": [],
                                     "probe_lit": []}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        rng = np.random.default_rng(1)
        sky = rng.uniform(0.5, 2.0, (512, 1024, 3)).astype(np.float32)
        sky[40:44, 300:304] = 5e4  # a sun: the load splits it off like a real sky's
        write_image(d / "sky1k.hdr", sky)
        for k in range(runs):
            steps = [{"wait_jobs": 60}, {"wait": 1}, {"report": str(d / f"s{k}.json")},
                     {"call": ["open_probe", str(d / "sky1k.hdr")]}, {"wait": 1}, {"wait_jobs": 60}, {"wait": 1},
                     {"report": str(d / f"p{k}.json")}]  # fmt: skip
            (d / "script.json").write_text(json.dumps({"timeout": 120, "steps": steps}))
            t0 = time.time()
            proc = subprocess.run([sys.executable, "-m", "relightviewer", "view", "--script", str(d / "script.json"),
                                   "--exposure", "0"], capture_output=True, text=True, cwd=d, timeout=300)  # fmt: skip
            if proc.returncode != 0:
                sys.exit(f"viewer failed ({proc.returncode}): {proc.stderr[-2000:]}")
            start = json.loads((d / f"s{k}.json").read_text())["startup"]
            for key in ("window", "app", "first_frame", "idle"):
                marks[key].append(start[key] - t0)
            messages = json.loads((d / f"p{k}.json").read_text())["messages"]
            loaded = [t for _, t in messages if t.startswith("probe 'sky1k' loaded (")]
            if loaded:
                marks["probe"].append(float(loaded[-1].split("(")[1].split(" s)")[0]))
            quick = [t for _, t in messages if t.startswith("probe 'sky1k' lit by a quick stand-in (")]
            if quick:
                marks["probe_lit"].append(float(quick[-1].split("(")[1].split(" s)")[0]))

    def row(name, values, goal):
        if not values:
            return f"| {name} | - | - | - | {goal} |"
        return (f"| {name} | {statistics.median(values):.2f} | {min(values):.2f} | {max(values):.2f} | {goal} |")

    print(f"Viewer start-up, {runs} launches of `relightviewer view` (1280x720 pyglet window, "
          f"display {os.environ.get('DISPLAY', '')}), seconds from launch\n")  # fmt: skip
    print("| mark | median s | min s | max s | goal |")
    print("|---|---:|---:|---:|---|")
    print(row("window shown", marks["window"], "-"))
    print(row("viewer ready (default scene read and uploaded, ImGui, panel state)", marks["app"], "-"))
    print(row("first frame drawn (default scene lit)", marks["first_frame"], "3 s"))
    print(row("no job left (sun split off the default probe)", marks["idle"], "-"))
    print(row("1024x512 probe opened: first lit (the quick stand-in)", marks["probe_lit"], "0.5 s"))
    print(row("1024x512 probe opened: load job (read, cube, SH) until shown in full", marks["probe"], "-"))


if __name__ == "__main__":
    main()
