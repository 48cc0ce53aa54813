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
- *baseline REV* (``--baseline REV``): the renderer of git revision REV (its ``relightviewer/``,
  ``shaders/`` and ``assets/`` extracted with ``git archive``) in a child process drawing the same
  frames — same camera path, same settings — interleaved with this process's rows (one frame
  each in turn, the other process idle meanwhile), so before/after numbers come from one run.
- *A/B* rows: one optimisation of this revision switched off on the same renderer
  (``SceneRenderer.sh_per_vertex``, ``.background_sampler``).
- peers: the same exposure change done in software — the numpy reference tone mapper over the
  read-back HDR frame (:func:`relightviewer.render.tonemap.tonemap_reference`), the way a CPU
  viewer (and the thesis, ~10 s) would — and the cost of reading the frames back.

Usage::

    .venv/bin/python benchmarks/bench_render.py            # 1920x1080 and 1280x720
    .venv/bin/python benchmarks/bench_render.py --sizes 1920x1080 --repeat 30
    .venv/bin/python benchmarks/bench_render.py --baseline d9929bf   # before/after in one run
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from relightviewer.lighting import TimeOfDay
from relightviewer.lighting.probes import probe_irradiance_sh, probe_to_cube
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.headless import create_headless_context
from relightviewer.render.renderer import SceneRenderer
from relightviewer.render.tonemap import tonemap_reference
from relightviewer.scene import default_scene

#: The child process that draws the baseline revision's frames (only API every revision has).
_BASELINE_CHILD = r'''
import sys, time
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.headless import create_headless_context
from relightviewer.render.renderer import SceneRenderer
from relightviewer.scene import default_scene
ctx = create_headless_context()
r = SceneRenderer(ctx)
scene = default_scene()
r.set_scene(scene)
r.use_probe("noon")
cam = OrbitCamera()
cam.frame(*scene.bounds(focus_only=True))
s = RenderSettings(exposure=-1.0)
print("ready", flush=True)
i = 0
for line in sys.stdin:
    op, w, h = line.split()
    w, h = int(w), int(h)
    st = s.copy(sun_shadows=True) if op == "shadows" else s
    if op == "shadows":
        r.render(cam, st, w, h)  # untimed: the noon shadow map, as in the parent
        ctx.finish()
    i += 1
    cam.orbit(2.0 if i % 2 else -2.0, 0.0)
    t0 = time.perf_counter()
    r.render(cam, st, w, h)
    ctx.finish()
    print(f"{time.perf_counter() - t0:.9f}", flush=True)
'''


class Baseline:
    """The renderer of another git revision in a child process, one timed frame per request."""

    def __init__(self, rev: str) -> None:
        root = Path(__file__).resolve().parent.parent
        self.rev = subprocess.run(["git", "rev-parse", "--short", rev], cwd=root, check=True,
                                  capture_output=True, text=True).stdout.strip()
        self.dir = Path(tempfile.mkdtemp(prefix="bench_render_baseline_"))
        archive = subprocess.run(["git", "archive", self.rev, "relightviewer", "shaders", "assets"], cwd=root,
                                 check=True, capture_output=True).stdout
        with tarfile.open(fileobj=__import__("io").BytesIO(archive)) as tar:
            tar.extractall(self.dir, filter="data")
        env = dict(os.environ, PYTHONPATH=str(self.dir))
        self.proc = subprocess.Popen([sys.executable, "-c", _BASELINE_CHILD], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env, cwd=self.dir)
        if self.proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the baseline {self.rev} did not start")

    def frame(self, op: str, width: int, height: int) -> float:
        self.proc.stdin.write(f"{op} {width} {height}\n")
        self.proc.stdin.flush()
        return float(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)
        shutil.rmtree(self.dir, ignore_errors=True)


def bench_size(ctx, renderer, cam, width, height, repeat, day=None, baseline: Baseline | None = None):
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

    def ab(attribute):
        def fn():
            setattr(renderer, attribute, False)
            try:
                full()
            finally:
                setattr(renderer, attribute, True)
        return fn

    ops = {
        "full frame (scene redrawn)": full,
        "full frame, sun shadows on": full_shadows,
    }
    if baseline is not None:
        ops[f"baseline {baseline.rev}: full frame"] = "baseline full"
        ops[f"baseline {baseline.rev}: full frame, sun shadows on"] = "baseline shadows"
    ops.update({
        "  A/B: SH per pixel on flat parts (sh_per_vertex=False)": ab("sh_per_vertex"),
        "  A/B: background through the cube's mip filter (background_sampler=False)": ab("background_sampler"),
        "  background only (no model)": background_only,
        "exposure change (tone-map pass only)": exposure_gpu,
        "gamma change": gamma,
        "read_hdr() (float32 readback)": lambda: renderer.read_hdr(),
        "read_ldr() (8-bit readback)": lambda: renderer.read_ldr(),
        "read_hdr(max_size=256) (GPU mip level, auto exposure)": lambda: renderer.read_hdr(max_size=256),
    })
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
            if isinstance(fn, str):  # the baseline's child process times its own frame
                times[name].append(baseline.frame(fn.split()[1], width, height))
                continue
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
        use_noon()
        same_frame()
        exposure()  # CPU cost of an exposure change: render() up to the return, before finish()
    rows = [(name, min(v) * 1e3, statistics.median(v) * 1e3) for name, v in times.items()]
    at = [r[0] for r in rows].index("exposure change (tone-map pass only)") + 1
    rows.insert(at, ("  of which CPU in render()", min(cpu) * 1e3, statistics.median(cpu) * 1e3))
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
    parser.add_argument("--baseline", metavar="REV", help="also time the renderer of this git revision "
                        "(interleaved, in a child process)")
    args = parser.parse_args()
    baseline = Baseline(args.baseline) if args.baseline else None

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
        rows = bench_size(ctx, renderer, cam, w, h, args.repeat, day, baseline)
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
              f"time-of-day step {tod:.1f} ms vs {tod_peer:.1f} ms re-uploading ({tod_peer / tod:.1f}x faster)")
        if baseline is not None:
            base = by[f"baseline {baseline.rev}: full frame"]
            base_sh = by[f"baseline {baseline.rev}: full frame, sun shadows on"]
            print(f"vs baseline {baseline.rev}: full frame {base:.1f} -> {full:.1f} ms ({base / full:.2f}x), "
                  f"sun shadows on {base_sh:.1f} -> {full_sh:.1f} ms ({base_sh / full_sh:.2f}x)"
                  + (f"; goal 33 ms: {'met' if full <= 33.0 else f'{full - 33.0:+.1f} ms to go'}"
                     if (w, h) == (1920, 1080) else ""))
        print()
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    if baseline is not None:
        baseline.close()
    renderer.release()
    ctx.release()


if __name__ == "__main__":
    main()
