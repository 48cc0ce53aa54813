"""Renderer benchmark: frame time of the default scene offscreen, and the cost of an exposure change.

Frames are drawn the way the viewer and the command line draw them since issue 13: a
:class:`~relightviewer.render.view.SceneView` — the GL-free
:class:`~relightviewer.lighting.session.LightingSession` resolves the frame's lighting into a
``FrameLighting`` and :class:`~relightviewer.render.renderer.SceneRenderer` draws it — so every
timed frame includes ``resolve()``.

Prints markdown tables.  Measured through EGL on whatever GL the machine has (llvmpipe here).
Every number is the minimum over ``--repeat`` frames (the least-disturbed run on a shared
machine), with the median beside it; the operations are interleaved (each repetition runs each
once) so that load from other processes hits all rows alike; each frame ends with
``ctx.finish()`` so GPU work is included.

Rows
----
- *full frame*: the camera moves every frame, so the scene is redrawn (model + background into
  the 8-bit target; since 2026-12-21 a camera-only move leaves the float32 HDR target unwritten,
  :class:`~relightviewer.render.targets.HdrOnDemand`, as the viewer's orbit does, and since 22:45
  its background comes from the tone-mapped display cube), sun shadows off (the viewer's default
  is on since 2026-12-21: that is the *sun shadows on* row).  Every orbiting row (and the
  baseline's) first draws an untimed frame with its settings and an untimed orbit step, so the
  timed one is a camera-only move with the display cube of its settings built (up to 2026-12-21
  22:40 only the shadow rows drew one untimed frame: the others followed a row of other settings
  and so wrote the HDR target — their "full frame" rows were HDR frames).
- *exposure change*: only the exposure moves: one full-screen tone-mapping pass over the kept
  HDR frame; "CPU" is the time spent in ``render()`` before ``ctx.finish()`` (uniform updates and
  command submission), i.e. what the UI thread pays.
- *full frame, sun shadows on*: the same moving camera with ``sun_shadows=True`` (the noon
  probe's sun as a directional light, 2048² shadow map kept while the sun stands still): the
  per-frame price of shadows is the shadow-map lookup per model pixel (one hardware 2×2 tap at
  the default softness since issue 12; four before).
- *full frame, sun shadows on, softness 4 (four taps)*: the same with
  ``shadow_softness=4``: four hardware-compared 2×2 taps 2 texels out, the filter every shadowed
  frame used before issue 12 (then at ±0.5 texels, softness 1); since issue 12 softness ≤ 1 (the
  default) is one such tap.
- *full frame, sun shadows on, 1024² map*: the default filter on a map of a quarter the texels
  (``shadow_map_size=1024``): what the lookups' memory traffic costs.
- *orbit frame after an exposure change (display cube rebuilt), sun shadows on*: the first orbit
  frame after the exposure moved (untimed: the frame at the new exposure), so the tone-mapped
  display cube of the background is rebuilt in it (six faces of the environment's size).
- ``--shadows-only``: just the full-frame rows with shadows off/on (and their baselines) — the
  figures of benchmarks/render.md's shadow section — with the process's CPU time per frame
  beside the wall time (every thread, llvmpipe's included: on a shared, loaded machine the
  work done is steadier than the wall time it took).
- *time-of-day step*: ``LightingSession.set_hour(hour)`` (``day.at(hour)`` + ``set_state``; up
  to issue 13 ``SceneRenderer.set_lighting(day.at(hour))``) with a new hour each time, then a
  frame with shadows on (the sun moved, so the shadow map is re-rendered); "CPU in set_hour()"
  is what a slider drag pays per step outside the frame.  Peer: what the GUI did before a
  directional sun existed — paint the sun back into the cross-faded remainder
  (``LightingState.probe_with_sun``), convert it to a cube, project its SH, add it to the session
  as a probe (uploaded by the next frame), then draw the frame (shadows off: the sun is in the
  probe).
- *baseline REV* (``--baseline REV[,REV...]``): the renderer of git revision REV (its
  ``relightviewer/``, ``shaders/`` and ``assets/`` extracted with ``git archive``) in a child
  process drawing the same frames — same camera path, same settings: a full frame, a full frame
  with sun shadows, an exposure change — interleaved with this process's rows (one frame each
  in turn, the other process idle meanwhile), so before/after numbers come from one run;
  several revisions (comma-separated) each get a child and their own rows; the child draws with
  the model's occlusion where REV has it (``SceneView.prepare_occlusion``), as the parent's rows
  do (up to 2026-12-21 it drew without: not like-for-like).  The child uses the
  API of the revision it runs: a ``SceneView`` where REV has ``relightviewer/render/view.py``
  (issue 13 and later), else ``SceneRenderer`` with ``use_probe`` (the renderer kept the
  lighting then).
- *A/B rows: dropped.*  Up to issue 13 two rows switched one optimisation off on the same
  renderer (``SceneRenderer.sh_per_vertex=False``: SH per pixel on flat parts;
  ``.background_sampler=False``: the background through the cube's mip filter; a third switch,
  ``texel_components``, had no row).  The switches left production code in issue 13; the chosen
  paths (SH per vertex on flat parts, the lod-0 ``LINEAR`` background sampler, RGBA32F texels)
  are the only ones.  Figures from the last run before removal (2026-12-12 23:58 UTC, min /
  median ms, 1920x1080 then 1280x720; full frame 27.62 / 29.32 and 26.12 / 28.46):
  ``sh_per_vertex=False`` 43.77 / 49.37 and 41.87 / 43.45; ``background_sampler=False``
  29.44 / 31.13 and 29.34 / 30.47 (benchmarks/render.md).
- peers: the same exposure change done in software — the numpy reference tone mapper over the
  read-back HDR frame (:func:`relightviewer.render.tonemap.tonemap_reference`), the way a CPU
  viewer (and the thesis, ~10 s) would — and the cost of reading the frames back.

- ``--count REV[,REV...]`` (``.`` = the working tree): no timing; each revision's renderer draws
  ``--repeat`` frames of the default setting (occlusion and sun shadows on), the same with the
  HDR target written on every frame (``default-hdr``: before ``HdrOnDemand``, 2026-12-21, every
  frame was; since, an orbit frame — every frame these settings draw — leaves it unwritten),
  the default with the exact background (``exact-background``: the display cube off; since
  2026-12-21 22:45 an orbit frame reads its background from the tone-mapped display cube,
  :class:`~relightviewer.render.background.DisplayBackground`; before, the same as ``default``),
  shadows off and the background alone in a child process under ``perf stat`` (counters on only around those
  frames, through perf's control fifo), ``--count-runs`` runs alternating between the
  revisions: user-space instructions per frame (all threads; the work, which other
  processes' load does not change) and cycles (nearer the time, but inflated by a loaded
  machine's shared caches).  Needs ``perf`` and ``kernel.perf_event_paranoid`` <= 2.

Usage::

    .venv/bin/python benchmarks/bench_render.py            # 1920x1080 and 1280x720
    .venv/bin/python benchmarks/bench_render.py --sizes 1920x1080 --repeat 30
    .venv/bin/python benchmarks/bench_render.py --baseline d9929bf   # before/after in one run
    .venv/bin/python benchmarks/bench_render.py --baseline 0c1636d,0a5ecc1   # several revisions
    .venv/bin/python benchmarks/bench_render.py --sizes 1280x720 --repeat 5   # quick
    .venv/bin/python benchmarks/bench_render.py --sizes 1920x1080 --shadows-only --baseline bbeeb1e
    .venv/bin/python benchmarks/bench_render.py --sizes 1920x1080 --repeat 10 --count 967224d,.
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
from relightviewer.lighting.session import PreparedProbe
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.headless import create_headless_context
from relightviewer.render.tonemap import tonemap_reference
from relightviewer.render.view import SceneView
from relightviewer.scene import default_scene

#: The child process that draws the baseline revision's frames, with the API that revision has:
#: a SceneView (lighting session + renderer, issue 13 and later) or the SceneRenderer that kept
#: the lighting itself (``use_probe``); both draw with ``render(camera, settings, w, h)``.
_BASELINE_CHILD = r'''
import sys, time
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.headless import create_headless_context
from relightviewer.scene import default_scene
ctx = create_headless_context()
scene = default_scene()
try:
    from relightviewer.render.view import SceneView
except ImportError:  # before issue 13
    from relightviewer.render.renderer import SceneRenderer
    r = SceneRenderer(ctx)
    r.set_scene(scene)
    r.use_probe("noon")
else:
    r = SceneView(ctx, scene)
    r.lighting.select("noon")
    if hasattr(r, "prepare_occlusion"):  # as the parent's frames: with the model's occlusion
        r.set_occlusion(r.prepare_occlusion())
cam = OrbitCamera()
cam.frame(*scene.bounds(focus_only=True))
s = RenderSettings(exposure=-1.0, sun_shadows=False)
print("ready", flush=True)
i = 0
for line in sys.stdin:
    op, w, h = line.split()
    w, h = int(w), int(h)
    st = s.copy(sun_shadows=True) if op == "shadows" else s
    if op in ("full", "shadows", "exposure"):
        r.render(cam, st, w, h)  # untimed, as in the parent: the row's settings, the shadow map / the kept frame
        if op != "exposure":  # and an orbit step
            cam.orbit(2.0 if i % 2 else -2.0, 0.0)
            r.render(cam, st, w, h)
        ctx.finish()
    i += 1
    if op == "exposure":  # only the exposure moves: the tone-mapping pass over the kept HDR frame
        st = s.copy(exposure=-1.0 + 0.001 * i)
    else:
        cam.orbit(2.0 if i % 2 else -2.0, 0.0)
    c0 = time.process_time()
    t0 = time.perf_counter()
    r.render(cam, st, w, h)
    t1 = time.perf_counter()  # CPU in render(): up to the return, before finish()
    ctx.finish()
    print(f"{time.perf_counter() - t0:.9f} {t1 - t0:.9f} {time.process_time() - c0:.9f}", flush=True)
'''


#: ``--count``: the child that draws frames of one setting while ``perf stat`` counts them.  The
#: counters start disabled (``perf stat -D -1``) and are switched on and off through perf's
#: control fifo around the timed frames, so start-up (imports, occlusion, compiles) is left out.
_COUNT_CHILD = r'''
import os, sys
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.headless import create_headless_context
from relightviewer.render.view import SceneView
from relightviewer.scene import default_scene
op, w, h, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
ctx = create_headless_context()
scene = default_scene()
view = SceneView(ctx, scene)
view.lighting.select("noon")
if hasattr(view, "prepare_occlusion"):
    view.set_occlusion(view.prepare_occlusion())
cam = OrbitCamera()
cam.frame(*scene.bounds(focus_only=True))
base = RenderSettings(exposure=-1.0)  # the defaults: occlusion and sun shadows on
s = {"default": base, "default-hdr": base, "exact-background": base, "shadows-off": base.copy(sun_shadows=False),
     "background": base.copy(show_model=False)}[op]
if op == "default-hdr" and hasattr(view.renderer, "hdr_on_demand"):  # the HDR target written every frame
    view.renderer.hdr_on_demand.enabled = False
if op == "exact-background" and hasattr(view.renderer, "display_background"):  # no display cube
    view.renderer.display_background.enabled = False
def frame(i):
    cam.orbit(2.0 if i % 2 else -2.0, 0.0)
    view.render(cam, s, w, h)
    ctx.finish()
for i in range(3):
    frame(i)
def control(word):
    with open(os.environ["BENCH_PERF_CTL"], "w") as f:
        f.write(word + "\n")
    with open(os.environ["BENCH_PERF_ACK"]) as f:
        f.read(5)
control("enable")
for i in range(n):
    frame(i)
control("disable")
'''

#: The settings ``--count`` draws (the child's ``op``).
COUNT_OPS = ("default", "default-hdr", "exact-background", "shadows-off", "background")


def count_frames(revs: list[str], width: int, height: int, frames: int, runs: int) -> None:
    """``--count``: user-space instructions and cycles per frame (every thread, llvmpipe's
    included) of each revision's renderer (``.`` = the working tree), counted by ``perf stat``
    in child processes; runs alternate between the revisions, min and median over ``runs``.
    Instructions are a measure of the work that other processes' load does not change (the
    same frame gives the same count to ~0.1 %); cycles are nearer the time but grow with the
    load (shared caches)."""
    if shutil.which("perf") is None:
        sys.exit("bench_render: --count needs perf (linux-perf) on the PATH")
    trees = []
    for rev in revs:
        if rev in (".", "worktree"):
            trees.append(("worktree", Path(__file__).resolve().parent.parent, False))
        else:
            short, folder = extract_revision(rev)
            trees.append((short, folder, True))
    counts = {(name, op): [] for name, _, _ in trees for op in COUNT_OPS}
    work = Path(tempfile.mkdtemp(prefix="bench_render_count_"))
    try:
        ctl, ack = work / "ctl", work / "ack"
        os.mkfifo(ctl)
        os.mkfifo(ack)
        for _ in range(runs):
            for op in COUNT_OPS:
                for name, folder, _ in trees:
                    out = work / "perf.csv"
                    env = dict(os.environ, PYTHONPATH=str(folder), BENCH_PERF_CTL=str(ctl), BENCH_PERF_ACK=str(ack))
                    cmd = ["perf", "stat", "-D", "-1", "--control", f"fifo:{ctl},{ack}", "-x,", "-o", str(out),
                           "-e", "instructions:u,cycles:u", sys.executable, "-c", _COUNT_CHILD, op,
                           str(width), str(height), str(frames)]  # fmt: skip
                    proc = subprocess.run(cmd, cwd=folder, env=env, stderr=subprocess.PIPE, text=True)
                    if proc.returncode:
                        sys.exit(f"bench_render: perf stat of {name} failed:\n{proc.stderr[-2000:]}")
                    values = {}
                    for line in out.read_text().splitlines():
                        cols = line.split(",")
                        if len(cols) > 2 and cols[0].replace(".", "").isdigit():
                            values[cols[2]] = float(cols[0]) / frames
                    counts[(name, op)].append((values["instructions:u"], values["cycles:u"]))
    finally:
        shutil.rmtree(work, ignore_errors=True)
        for _, folder, temporary in trees:
            if temporary:
                shutil.rmtree(folder, ignore_errors=True)
    print(f"## {width}x{height}: per frame, M instructions / M cycles (user space, all threads; "
          f"{frames} frames a run, min and median of {runs} runs)\n")
    print("| renderer | setting | instructions min | median | cycles min | median |")
    print("|---|---|---:|---:|---:|---:|")
    for (name, op), v in counts.items():
        ins, cyc = [a for a, _ in v], [b for _, b in v]
        print(f"| {name} | {op} | {min(ins) / 1e6:.1f} | {statistics.median(ins) / 1e6:.1f} | "
              f"{min(cyc) / 1e6:.1f} | {statistics.median(cyc) / 1e6:.1f} |")
    first = trees[0][0]
    for name, _, _ in trees[1:]:
        for op in COUNT_OPS:
            a = min(x for x, _ in counts[(first, op)])
            b = min(x for x, _ in counts[(name, op)])
            print(f"\n{op}: {name} {b / 1e6:.1f} M vs {first} {a / 1e6:.1f} M instructions ({b / a - 1:+.1%})", end="")
    print("\n")


def extract_revision(rev: str) -> tuple[str, Path]:
    """``(short hash, folder)``: git revision ``rev``'s ``relightviewer/``, ``shaders/`` and
    ``assets/`` extracted with ``git archive`` into a new temporary folder."""
    root = Path(__file__).resolve().parent.parent
    short = subprocess.run(["git", "rev-parse", "--short", rev], cwd=root, check=True,
                           capture_output=True, text=True).stdout.strip()
    folder = Path(tempfile.mkdtemp(prefix="bench_render_baseline_"))
    archive = subprocess.run(["git", "archive", short, "relightviewer", "shaders", "assets"], cwd=root,
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=__import__("io").BytesIO(archive)) as tar:
        tar.extractall(folder, filter="data")
    return short, folder


class Baseline:
    """The renderer of another git revision in a child process, one timed frame per request.

    :attr:`cpu` keeps, per operation, the seconds its frames spent in ``render()`` before
    ``ctx.finish()``; :attr:`process_cpu` the process's CPU seconds per frame (every thread:
    llvmpipe's rasteriser threads included)."""

    def __init__(self, rev: str) -> None:
        self.rev, self.dir = extract_revision(rev)
        env = dict(os.environ, PYTHONPATH=str(self.dir))
        self.proc = subprocess.Popen([sys.executable, "-c", _BASELINE_CHILD], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env, cwd=self.dir)
        if self.proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the baseline {self.rev} did not start")
        self.cpu: dict[str, list[float]] = {}
        self.process_cpu: dict[str, list[float]] = {}

    def frame(self, op: str, width: int, height: int) -> float:
        """Wall seconds of one frame of ``op`` (``full``, ``shadows`` or ``exposure``)."""
        self.proc.stdin.write(f"{op} {width} {height}\n")
        self.proc.stdin.flush()
        wall, cpu, process_cpu = (float(v) for v in self.proc.stdout.readline().split())
        self.cpu.setdefault(op, []).append(cpu)
        self.process_cpu.setdefault(op, []).append(process_cpu)
        return wall

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)
        shutil.rmtree(self.dir, ignore_errors=True)


def bench_size(ctx, view: SceneView, cam, width, height, repeat, day=None, baselines: tuple[Baseline, ...] = (),
               shadows_only: bool = False):
    """Interleaved timing: every repetition runs every operation once, so load spikes on a shared
    machine hit all rows alike; returns ``[(name, min ms, median ms)]``.  ``day``: the session
    already holds it (``LightingSession.set_time_of_day``); ``shadows_only``: the full-frame rows
    with shadows off and on only (and the baselines')."""
    lighting = view.lighting
    s = RenderSettings(exposure=-1.0, sun_shadows=False)
    view.render(cam, s, width, height)
    ctx.finish()
    state = {"i": 0}

    def orbiting(settings):
        """A timed full frame with ``settings``: the camera moves 2° each time (the scene redrawn)."""

        def frame():
            state["i"] += 1
            cam.orbit(2.0 if state["i"] % 2 else -2.0, 0.0)
            view.render(cam, settings, width, height)
            ctx.finish()

        frame.settings = settings  # the loop's untimed frames first: the timed one moves the camera only
        return frame

    full = orbiting(s)
    background_only = orbiting(s.copy(show_model=False))

    cpu = []

    def exposure():
        state["i"] += 1
        t0 = time.perf_counter()
        view.render(cam, s.copy(exposure=-1.0 - 0.001 * state["i"]), width, height)
        cpu.append(time.perf_counter() - t0)
        ctx.finish()

    def same_frame():  # untimed setup: the scene frame the tone-map-only rows start from
        view.render(cam, s, width, height)
        ctx.finish()

    def exposure_gpu():
        state["i"] += 1
        view.render(cam, s.copy(exposure=-1.0 + 0.001 * state["i"]), width, height)
        ctx.finish()

    def gamma():
        state["i"] += 1
        view.render(cam, s.copy(gamma=2.0 + 0.001 * state["i"]), width, height)
        ctx.finish()

    shadow_s = s.copy(sun_shadows=True)
    soft_s = shadow_s.copy(shadow_softness=4.0)
    small_s = shadow_s.copy(shadow_map_size=1024)
    full_shadows = orbiting(shadow_s)

    def use_noon():  # untimed setup: back to the scene's noon probe after a time-of-day row
        if lighting.current != "noon":
            lighting.select("noon")

    set_hour_cpu = []

    def time_step():
        state["i"] += 1
        hour = 10.0 + (state["i"] % 40) * 0.1
        t0 = time.perf_counter()
        lighting.set_hour(hour)
        set_hour_cpu.append(time.perf_counter() - t0)
        view.render(cam, shadow_s, width, height)
        ctx.finish()

    peer_cpu = []

    def time_step_peer():
        state["i"] += 1
        t0 = time.perf_counter()
        st = day.at(10.0 + (state["i"] % 40) * 0.1)
        image = st.probe_with_sun()
        cube = probe_to_cube(image, "latlong", lighting.cube_size)
        sh = probe_irradiance_sh(image, "latlong", lighting.sh_window)
        peer_cpu.append(time.perf_counter() - t0)
        lighting.add_probe(PreparedProbe("time of day (peer)", cube, sh))  # uploaded by the frame
        view.render(cam, s, width, height)
        ctx.finish()

    def new_exposure():  # untimed setup of the next row: a frame at a new exposure
        state["i"] += 1
        state["st"] = shadow_s.copy(exposure=-1.0 + 0.001 * state["i"])
        view.render(cam, state["st"], width, height)
        ctx.finish()

    def rebuild():  # the orbit frame after it: the display cube rebuilt
        cam.orbit(2.0 if state["i"] % 2 else -2.0, 0.0)
        view.render(cam, state["st"], width, height)
        ctx.finish()

    rebuild_row = "orbit frame after an exposure change (display cube rebuilt), sun shadows on"

    ops = {
        "full frame (scene redrawn)": full,
        "full frame, occlusion off": orbiting(s.copy(occlusion=False)),
        "full frame, sun shadows on": full_shadows,
        "full frame, sun shadows on, softness 4 (four taps)": orbiting(soft_s),
        "full frame, sun shadows on, 1024² map": orbiting(small_s),
    }
    for k, baseline in enumerate(baselines):
        ops[f"baseline {baseline.rev}: full frame"] = (k, "full")
        ops[f"baseline {baseline.rev}: full frame, sun shadows on"] = (k, "shadows")
        if not shadows_only:
            ops[f"baseline {baseline.rev}: exposure change (tone-map pass only)"] = (k, "exposure")
    if shadows_only:
        day = None
    ops.update({} if shadows_only else {
        "  background only (no model)": background_only,
        "  background only, blur 0.3 (mip chain: the scene's probes carry no glossy levels)":
            orbiting(s.copy(show_model=False, background_blur=0.3)),
        "full frame, background blur 0.3": orbiting(s.copy(background_blur=0.3)),
        rebuild_row: rebuild,
        "exposure change (tone-map pass only)": exposure_gpu,
        "gamma change": gamma,
        "read_hdr() (float32 readback)": lambda: view.read_hdr(),
        "read_ldr() (8-bit readback)": lambda: view.read_ldr(),
        "read_hdr(max_size=256) (GPU mip level, auto exposure)": lambda: view.read_hdr(max_size=256),
    })
    view.render(cam, s, width, height)
    hdr = view.read_hdr()
    if not shadows_only:
        ops["peer: numpy tone map of the frame (CPU)"] = lambda: tonemap_reference(hdr, -1.0 + 0.001 * state["i"], 2.2)
    if day is not None:
        ops["time-of-day step: set_hour + frame (shadow map re-rendered)"] = time_step
        ops["peer: time-of-day step re-uploading the probe + frame"] = time_step_peer
    times = {name: [] for name in ops}
    process_cpu = {name: [] for name in ops}  # CPU seconds of the process (all threads) per frame
    needs_same_frame = {"exposure change (tone-map pass only)", "gamma change"}
    for _ in range(repeat):
        for name, fn in ops.items():
            if not name.startswith("time-of-day") and not name.startswith("peer: time"):
                use_noon()
            if name in needs_same_frame:
                same_frame()
            if name == rebuild_row:
                new_exposure()
            if hasattr(fn, "settings"):  # untimed: a frame with the row's settings (the noon shadow map) and an
                view.render(cam, fn.settings, width, height)  # orbit step (its display cube built), so the timed
                fn()  # frame is a camera-only move, as in the viewer's orbit (the rebuild has its own row)
            if isinstance(fn, tuple):  # a baseline's child process times its own frame
                times[name].append(baselines[fn[0]].frame(fn[1], width, height))
                process_cpu[name].append(baselines[fn[0]].process_cpu[fn[1]][-1])
                continue
            c0 = time.process_time()
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
            process_cpu[name].append(time.process_time() - c0)
        if not shadows_only:
            use_noon()
            same_frame()
            exposure()  # CPU cost of an exposure change: render() up to the return, before finish()
    rows = [(name, min(v) * 1e3, statistics.median(v) * 1e3) for name, v in times.items()]
    if shadows_only:  # (name, min, median, CPU min, CPU median)
        return [(name, mn, med, min(process_cpu[name]) * 1e3, statistics.median(process_cpu[name]) * 1e3)
                for name, mn, med in rows]
    at = [r[0] for r in rows].index("exposure change (tone-map pass only)") + 1
    rows.insert(at, ("  of which CPU in render()", min(cpu) * 1e3, statistics.median(cpu) * 1e3))
    for baseline in baselines:
        at = [r[0] for r in rows].index(f"baseline {baseline.rev}: exposure change (tone-map pass only)") + 1
        c = baseline.cpu["exposure"][-repeat:]
        rows.insert(at, ("  of which CPU in render()", min(c) * 1e3, statistics.median(c) * 1e3))
    if day is not None:
        at = [r[0] for r in rows].index("time-of-day step: set_hour + frame (shadow map re-rendered)") + 1
        rows.insert(at, ("  of which CPU in set_hour()", min(set_hour_cpu) * 1e3,
                         statistics.median(set_hour_cpu) * 1e3))
        rows.append(("  of which CPU: probe_with_sun + cube + SH", min(peer_cpu) * 1e3,
                     statistics.median(peer_cpu) * 1e3))
    return rows


def print_shadow_rows(w: int, h: int, rows, by: dict, baselines) -> None:
    """The ``--shadows-only`` table and its summary lines."""
    full, full_sh = by["full frame (scene redrawn)"], by["full frame, sun shadows on"]
    print(f"## {w}x{h} (shadow rows)\n")
    print("| operation | min ms | median ms | CPU min ms | CPU median ms |")
    print("|---|---:|---:|---:|---:|")
    for name, mn, med, cmn, cmed in rows:
        print(f"| {name} | {mn:.2f} | {med:.2f} | {cmn:.2f} | {cmed:.2f} |")
    cpu = {r[0]: r[3] for r in rows}
    goal = "; goal 33 ms with shadows: " + ("met" if full_sh <= 33.0 else f"{full_sh - 33.0:+.1f} ms to go")
    print(f"\nsun shadows: {full_sh / full:.2f}x the frame time without ({full_sh - full:+.1f} ms)"
          + (goal if (w, h) == (1920, 1080) else "")
          + f"; CPU per frame {cpu['full frame, sun shadows on'] / cpu['full frame (scene redrawn)']:.2f}x "
          f"({cpu['full frame, sun shadows on'] - cpu['full frame (scene redrawn)']:+.1f} ms)")
    for baseline in baselines:
        base = by[f"baseline {baseline.rev}: full frame"]
        base_sh = by[f"baseline {baseline.rev}: full frame, sun shadows on"]
        print(f"vs baseline {baseline.rev}: full frame {base:.1f} -> {full:.1f} ms, "
              f"sun shadows on {base_sh:.1f} -> {full_sh:.1f} ms ({base_sh / full_sh:.2f}x; "
              f"its shadows cost {base_sh - base:+.1f} ms, now {full_sh - full:+.1f} ms)")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="1920x1080,1280x720")
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--shadows-only", action="store_true",
                        help="only the full-frame rows with sun shadows off and on (and the baselines')")
    parser.add_argument("--baseline", metavar="REV", help="also time the renderer of this git revision "
                        "(several: REV,REV,...) "
                        "(interleaved, in a child process)")
    parser.add_argument("--count", metavar="REV", help="instead of timing: count instructions and cycles per "
                        "frame with perf stat for these revisions (REV,REV,...; '.' = the working tree)")
    parser.add_argument("--count-runs", type=int, default=3, help="--count: runs per revision (default 3)")
    args = parser.parse_args()
    if args.count:
        w, h = (int(v) for v in args.sizes.split(",")[0].split("x"))
        count_frames(args.count.split(","), w, h, args.repeat, args.count_runs)
        return
    baselines = tuple(Baseline(rev) for rev in args.baseline.split(",")) if args.baseline else ()

    ctx = create_headless_context()
    view = SceneView(ctx)
    scene = default_scene()
    t0 = time.perf_counter()
    view.set_scene(scene)  # meshes uploaded, the default probe prepared by the session ...
    view.renderer.environments.upload(view.lighting.environments())  # ... and its cube uploaded
    upload = time.perf_counter() - t0
    cam = OrbitCamera()
    cam.frame(*scene.bounds(focus_only=True))
    t0 = time.perf_counter()
    day = TimeOfDay.from_scene(scene)
    t_day = time.perf_counter() - t0
    t0 = time.perf_counter()
    view.lighting.set_time_of_day(day)  # the remainders to cubes ...
    view.renderer.environments.upload(view.lighting.environments())  # ... and uploaded, once
    t_upload_day = time.perf_counter() - t0
    view.lighting.select("noon")
    t0 = time.perf_counter()
    occlusion = view.prepare_occlusion()  # as `render` and the viewer do (the viewer in a worker)
    t_occlusion = time.perf_counter() - t0
    view.set_occlusion(occlusion)

    print(f"# Renderer benchmark ({datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC)\n")
    print(f"- GL: {ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']}); CPU cores: {os.cpu_count()}; "
          f"load average at start: {os.getloadavg()[0]:.1f}; Python {platform.python_version()}")
    print(f"- scene: {scene.name} ({sum(len(p.indices) for p in scene.parts)} triangles, "
          f"{len(scene.parts)} parts, materials {sorted(scene.material_types())}); "
          f"set_scene (upload + compile + default probe) {upload * 1e3:.0f} ms")
    print(f"- time of day: TimeOfDay.from_scene {t_day * 1e3:.0f} ms ({len(day)} probes split once); "
          f"set_time_of_day (remainders to cubes + upload, once) {t_upload_day * 1e3:.0f} ms")
    print(f"- occlusion (the model's own, default on): precomputed in {t_occlusion:.2f} s ({occlusion.rays} rays, "
          f"Embree {occlusion.embree}); the frame rows draw with it, 'occlusion off' without")
    print(f"- each row: min and median over {args.repeat} frames, ms; goal: full frame with everything on "
          "(occlusion, sun shadows: the defaults) <= 33 ms at 1920x1080\n")
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.split("x"))
        rows = bench_size(ctx, view, cam, w, h, args.repeat, day, baselines, args.shadows_only)
        by = {r[0]: r[1] for r in rows}
        if args.shadows_only:
            print_shadow_rows(w, h, rows, by, baselines)
            continue
        full = by["full frame (scene redrawn)"]
        full_sh = by["full frame, sun shadows on"]
        numpy_tm = by["peer: numpy tone map of the frame (CPU)"]
        exp_gpu = by["exposure change (tone-map pass only)"]
        exp_cpu = rows[[r[0] for r in rows].index("exposure change (tone-map pass only)") + 1][1]
        tod = by["time-of-day step: set_hour + frame (shadow map re-rendered)"]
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
        for baseline in baselines:
            base = by[f"baseline {baseline.rev}: full frame"]
            base_sh = by[f"baseline {baseline.rev}: full frame, sun shadows on"]
            base_exp = by[f"baseline {baseline.rev}: exposure change (tone-map pass only)"]
            print(f"vs baseline {baseline.rev}: full frame {base:.1f} -> {full:.1f} ms ({base / full:.2f}x), "
                  f"sun shadows on {base_sh:.1f} -> {full_sh:.1f} ms ({base_sh / full_sh:.2f}x), "
                  f"exposure change {base_exp:.1f} -> {exp_gpu:.1f} ms ({base_exp / exp_gpu:.2f}x)"
                  + (f"; goal 33 ms with everything on (sun shadows): "
                     f"{'met' if full_sh <= 33.0 else f'{full_sh - 33.0:+.1f} ms to go'}"
                     if (w, h) == (1920, 1080) else ""))
        print()
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    for baseline in baselines:
        baseline.close()
    view.release()
    ctx.release()


if __name__ == "__main__":
    main()
