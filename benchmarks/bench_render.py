"""Renderer benchmark: frame time of the default scene offscreen, and the cost of an exposure change.

Prints markdown tables.  Measured through EGL on whatever GL the machine has (llvmpipe here).
Every number is the minimum over ``--repeat`` frames (the least-disturbed run on a shared
machine), with the median beside it; each frame ends with ``ctx.finish()`` so GPU work is
included.

Rows
----
- *full frame*: the camera moves every frame, so the scene is redrawn (model + background into
  the float32 HDR and 8-bit targets).
- *exposure change*: only the exposure moves: one full-screen tone-mapping pass over the kept
  HDR frame; "CPU" is the time spent in ``render()`` before ``ctx.finish()`` (uniform updates and
  command submission), i.e. what the UI thread pays.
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

from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.headless import create_headless_context
from relightviewer.render.renderer import SceneRenderer
from relightviewer.render.tonemap import tonemap_reference
from relightviewer.scene import default_scene


def _time(fn, repeat: int) -> tuple[float, float]:
    times = []
    for i in range(repeat):
        t0 = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t0)
    return min(times) * 1e3, statistics.median(times) * 1e3


def bench_size(ctx, renderer, cam, width, height, repeat):
    s = RenderSettings(exposure=-1.0)
    renderer.render(cam, s, width, height)
    ctx.finish()
    rows = []

    def full(i):
        cam.orbit(2.0 if i % 2 else -2.0, 0.0)
        renderer.render(cam, s, width, height)
        ctx.finish()

    rows.append(("full frame (scene redrawn)", *_time(full, repeat)))

    def full_no_model(i):
        cam.orbit(2.0 if i % 2 else -2.0, 0.0)
        renderer.render(cam, s.copy(show_model=False), width, height)
        ctx.finish()

    rows.append(("  background only", *_time(full_no_model, repeat)))

    cpu = []

    def exposure(i):
        t0 = time.perf_counter()
        renderer.render(cam, s.copy(exposure=-1.0 + 0.01 * (i + 1)), width, height)
        cpu.append(time.perf_counter() - t0)
        ctx.finish()

    rows.append(("exposure change (tone-map pass only)", *_time(exposure, repeat)))
    cpu_min, cpu_med = min(cpu) * 1e3, statistics.median(cpu) * 1e3
    rows.append(("  of which CPU in render()", cpu_min, cpu_med))

    def gamma(i):
        renderer.render(cam, s.copy(gamma=2.0 + 0.01 * (i + 1)), width, height)
        ctx.finish()

    rows.append(("gamma change", *_time(gamma, repeat)))
    hdr = renderer.read_hdr()
    rows.append(("read_hdr() (float32 readback)", *_time(lambda i: renderer.read_hdr(), max(3, repeat // 3))))
    rows.append(("read_ldr() (8-bit readback)", *_time(lambda i: renderer.read_ldr(), max(3, repeat // 3))))
    rows.append(("peer: numpy tone map of the frame (CPU)",
                 *_time(lambda i: tonemap_reference(hdr, -1.0 + 0.01 * i, 2.2), max(3, repeat // 3))))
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

    print(f"# Renderer benchmark ({datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC)\n")
    print(f"- GL: {ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']}); CPU cores: {os.cpu_count()}; "
          f"load average at start: {os.getloadavg()[0]:.1f}; Python {platform.python_version()}")
    print(f"- scene: {scene.name} ({sum(len(p.indices) for p in scene.parts)} triangles, "
          f"{len(scene.parts)} parts, materials {sorted(scene.material_types())}); "
          f"set_scene (upload + compile + default probe) {upload * 1e3:.0f} ms")
    print(f"- each row: min and median over {args.repeat} frames, ms; goal: full frame <= 33 ms at 1920x1080\n")
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.split("x"))
        rows = bench_size(ctx, renderer, cam, w, h, args.repeat)
        full = rows[0][1]
        numpy_tm = rows[-1][1]
        exp_gpu = rows[2][1]
        print(f"## {w}x{h}\n")
        print("| operation | min ms | median ms |")
        print("|---|---:|---:|")
        for name, mn, med in rows:
            print(f"| {name} | {mn:.2f} | {med:.2f} |")
        print(f"\nfull frame: {1e3 / full:.1f} fps at best; exposure change on the GPU is "
              f"{numpy_tm / exp_gpu:.1f}x faster than the numpy tone map and costs "
              f"{rows[3][1]:.2f} ms of CPU ({numpy_tm / max(rows[3][1], 1e-6):.0f}x less CPU than numpy)\n")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    renderer.release()
    ctx.release()


if __name__ == "__main__":
    main()
