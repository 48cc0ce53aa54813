"""Renderer benchmark: frame time of the default scene offscreen, and the cost of an exposure change.

Prints markdown tables.  Measured through EGL on whatever GL the machine has (llvmpipe here).
Every number is the minimum over ``--repeat`` frames (the least-disturbed run on a shared
machine), with the median beside it; the operations are interleaved (each repetition runs each
once) so that load from other processes hits all rows alike; each frame ends with
``ctx.finish()`` so GPU work is included.

Rows
----
- *full frame*: the camera moves every frame, so the scene is redrawn (model + background into
  the float32 HDR and 8-bit targets).
- *exposure change*: only the exposure moves: one full-screen tone-mapping pass over the kept
  HDR frame; "CPU" is the time spent in ``render()`` before ``ctx.finish()`` (uniform updates and
  command submission), i.e. what the UI thread pays.
- *full frame, sun shadows on*: the same moving camera with ``sun_shadows=True`` (the noon
  probe's sun as a directional light, 2048² shadow map kept while the sun stands still): the
  per-frame price of shadows is the 4 PCF taps per model pixel.
- *time-of-day step*: ``set_lighting(day.at(hour))`` with a new hour each time, then a frame
  with shadows on (the sun moved, so the shadow map is re-rendered); "CPU in set_lighting()"
  is what a slider drag pays per step outside the frame.  Peer: what the GUI did before
  ``set_lighting`` existed — paint the sun back into the cross-faded remainder
  (``LightingState.probe_with_sun``), convert it to a cube, project its SH and ``set_probe`` it,
  then draw the frame (shadows off: the sun is in the probe).
- peers: the same exposure change done in software — the numpy reference tone mapper over the
  read-back HDR frame (:func:`relightviewer.render.tonemap.tonemap_reference`), the way a CPU
  viewer (and the thesis, ~10 s) would — and the cost of reading the frames back.

Usage::

    .venv/bin/python benchmarks/bench_render.py            # 1920x1080 and 1280x720
    .venv/bin/python benchmarks/bench_render.py --sizes 1920x1080 --repeat 30
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time

from relightviewer.lighting import TimeOfDay
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.headless import create_headless_context
from relightviewer.render.lighting import probe_irradiance_sh, probe_to_cube
from relightviewer.render.renderer import SceneRenderer
from relightviewer.render.tonemap import tonemap_reference
from relightviewer.scene import default_scene


def bench_size(ctx, renderer, cam, width, height, repeat, day=None):
    """Interleaved timing: every repetition runs every operation once, so load spikes on a shared
    machine hit all rows alike; returns ``[(name, min ms, median ms)]``."""
    s = RenderSettings(exposure=-1.0)
    renderer.render(cam, s, width, height)
    ctx.finish()
    state = {"i": 0}

    def full():
        state["i"] += 1
        cam.orbit(2.0 if state["i"] % 2 else -2.0, 0.0)
        renderer.render(cam, s, width, height)
        ctx.finish()

    def background_only():
        state["i"] += 1
        cam.orbit(2.0 if state["i"] % 2 else -2.0, 0.0)
        renderer.render(cam, s.copy(show_model=False), width, height)
        ctx.finish()

    cpu = []

    def exposure():
        state["i"] += 1
        t0 = time.perf_counter()
        renderer.render(cam, s.copy(exposure=-1.0 - 0.001 * state["i"]), width, height)
        cpu.append(time.perf_counter() - t0)
        ctx.finish()

    def same_frame():  # untimed setup: the scene frame the tone-map-only rows start from
        renderer.render(cam, s, width, height)
        ctx.finish()

    def exposure_gpu():
        state["i"] += 1
        renderer.render(cam, s.copy(exposure=-1.0 + 0.001 * state["i"]), width, height)
        ctx.finish()

    def gamma():
        state["i"] += 1
        renderer.render(cam, s.copy(gamma=2.0 + 0.001 * state["i"]), width, height)
        ctx.finish()

    shadow_s = s.copy(sun_shadows=True)

    def full_shadows():
        state["i"] += 1
        cam.orbit(2.0 if state["i"] % 2 else -2.0, 0.0)
        renderer.render(cam, shadow_s, width, height)
        ctx.finish()

    def use_noon():  # untimed setup: back to the scene's noon probe after a time-of-day row
        if renderer.last_lighting.get("probes", ("noon",))[0] not in ("noon", "noon (sun split off)") \
                or renderer.probe_name != "noon":
            renderer.use_probe("noon")

    set_lighting_cpu = []

    def time_step():
        state["i"] += 1
        hour = 10.0 + (state["i"] % 40) * 0.1
        t0 = time.perf_counter()
        renderer.set_lighting(day.at(hour))
        set_lighting_cpu.append(time.perf_counter() - t0)
        renderer.render(cam, shadow_s, width, height)
        ctx.finish()

    peer_cpu = []

    def time_step_peer():
        state["i"] += 1
        t0 = time.perf_counter()
        st = day.at(10.0 + (state["i"] % 40) * 0.1)
        image = st.probe_with_sun()
        cube = probe_to_cube(image, "latlong", renderer.cube_size)
        sh = probe_irradiance_sh(image, "latlong", renderer.sh_window)
        peer_cpu.append(time.perf_counter() - t0)
        renderer.set_probe("time of day (peer)", cube, layout="cube", irradiance_sh=sh)
        renderer.render(cam, s, width, height)
        ctx.finish()

    ops = {
        "full frame (scene redrawn)": full,
        "full frame, sun shadows on": full_shadows,
        "  background only (no model)": background_only,
        "exposure change (tone-map pass only)": exposure_gpu,
        "gamma change": gamma,
        "read_hdr() (float32 readback)": lambda: renderer.read_hdr(),
        "read_ldr() (8-bit readback)": lambda: renderer.read_ldr(),
        "read_hdr(max_size=256) (GPU mip level, auto exposure)": lambda: renderer.read_hdr(max_size=256),
    }
    renderer.render(cam, s, width, height)
    hdr = renderer.read_hdr()
    ops["peer: numpy tone map of the frame (CPU)"] = lambda: tonemap_reference(hdr, -1.0 + 0.001 * state["i"], 2.2)
    if day is not None:
        ops["time-of-day step: set_lighting + frame (shadow map re-rendered)"] = time_step
        ops["peer: time-of-day step re-uploading the probe + frame"] = time_step_peer
    times = {name: [] for name in ops}
    needs_same_frame = {"exposure change (tone-map pass only)", "gamma change"}
    for _ in range(repeat):
        for name, fn in ops.items():
            if not name.startswith("time-of-day") and not name.startswith("peer: time"):
                use_noon()
            if name in needs_same_frame:
                same_frame()
            if name == "full frame, sun shadows on":
                renderer.render(cam, shadow_s, width, height)  # untimed: the noon shadow map
                ctx.finish()
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
        use_noon()
        same_frame()
        exposure()  # CPU cost of an exposure change: render() up to the return, before finish()
    rows = [(name, min(v) * 1e3, statistics.median(v) * 1e3) for name, v in times.items()]
    rows.insert(4, ("  of which CPU in render()", min(cpu) * 1e3, statistics.median(cpu) * 1e3))
    if day is not None:
        at = [r[0] for r in rows].index("time-of-day step: set_lighting + frame (shadow map re-rendered)") + 1
        rows.insert(at, ("  of which CPU in set_lighting()", min(set_lighting_cpu) * 1e3,
                         statistics.median(set_lighting_cpu) * 1e3))
        rows.append(("  of which CPU: probe_with_sun + cube + SH", min(peer_cpu) * 1e3,
                     statistics.median(peer_cpu) * 1e3))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="1920x1080,1280x720")
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()

    ctx = create_headless_context()
    renderer = SceneRenderer(ctx)
    scene = default_scene()
    t0 = time.perf_counter()
    renderer.set_scene(scene)
    upload = time.perf_counter() - t0
    cam = OrbitCamera()
    cam.frame(*scene.bounds(focus_only=True))
    t0 = time.perf_counter()
    day = TimeOfDay.from_scene(scene)
    t_day = time.perf_counter() - t0
    t0 = time.perf_counter()
    renderer.set_time_of_day(day)
    t_upload_day = time.perf_counter() - t0
    renderer.use_probe("noon")

    print(f"# Renderer benchmark ({datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC)\n")
    print(f"- GL: {ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']}); CPU cores: {os.cpu_count()}; "
          f"load average at start: {os.getloadavg()[0]:.1f}; Python {platform.python_version()}")
    print(f"- scene: {scene.name} ({sum(len(p.indices) for p in scene.parts)} triangles, "
          f"{len(scene.parts)} parts, materials {sorted(scene.material_types())}); "
          f"set_scene (upload + compile + default probe) {upload * 1e3:.0f} ms")
    print(f"- time of day: TimeOfDay.from_scene {t_day * 1e3:.0f} ms ({len(day)} probes split once); "
          f"set_time_of_day (remainders to cubes + upload, once) {t_upload_day * 1e3:.0f} ms")
    print(f"- each row: min and median over {args.repeat} frames, ms; goal: full frame <= 33 ms at 1920x1080\n")
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.split("x"))
        rows = bench_size(ctx, renderer, cam, w, h, args.repeat, day)
        by = {r[0]: r[1] for r in rows}
        full = by["full frame (scene redrawn)"]
        full_sh = by["full frame, sun shadows on"]
        numpy_tm = by["peer: numpy tone map of the frame (CPU)"]
        exp_gpu = by["exposure change (tone-map pass only)"]
        exp_cpu = by["  of which CPU in render()"]
        tod = by["time-of-day step: set_lighting + frame (shadow map re-rendered)"]
        tod_peer = by["peer: time-of-day step re-uploading the probe + frame"]
        print(f"## {w}x{h}\n")
        print("| operation | min ms | median ms |")
        print("|---|---:|---:|")
        for name, mn, med in rows:
            print(f"| {name} | {mn:.2f} | {med:.2f} |")
        print(f"\nfull frame: {1e3 / full:.1f} fps at best; exposure change on the GPU is "
              f"{numpy_tm / exp_gpu:.1f}x faster than the numpy tone map and costs "
              f"{exp_cpu:.2f} ms of CPU ({numpy_tm / max(exp_cpu, 1e-6):.0f}x less CPU than numpy)")
        print(f"sun shadows: {full_sh / full:.2f}x the frame time without ({full_sh - full:+.1f} ms); "
              f"time-of-day step {tod:.1f} ms vs {tod_peer:.1f} ms re-uploading ({tod_peer / tod:.1f}x faster)\n")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    renderer.release()
    ctx.release()


if __name__ == "__main__":
    main()
