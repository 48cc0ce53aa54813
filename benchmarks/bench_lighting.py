"""Lighting benchmark: what a time-of-day slider costs per frame, what a blend saves, and how
closely the split-off sun reproduces the full probe's irradiance.

    .venv/bin/python benchmarks/bench_lighting.py              # default scene day + a 1k day from shared probes
    .venv/bin/python benchmarks/bench_lighting.py --repeat 3 --calls 200

Tables:

1. ``TimeOfDay.at(hour)`` per call (a slider drag calls it every frame), the lazily blended
   remainder probe (read only when the probe texture must change), and the peer: recomputing
   per frame what ``at()`` caches — blend the two full probes, split the sun off the blend,
   project it onto SH.  (That peer also gets the sun wrong: two half suns; the ratio is the
   cost only.)  Times are best-of-``--repeat`` medians, wall and CPU (one BLAS thread).
2. Blending diffuse lighting by linearity vs recomputing it from the blended probe.
3. Irradiance with the sun split out vs left in: max error over a 32×16 grid of plane normals
   (every orientation) plus the sun-grazing plane, against full-resolution exact summation, in
   % of the mean irradiance.
4. Sun direction of the default scene's day between capture times against the synthetic sky's
   true solar position (solar path fit vs great circle).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from datetime import UTC, datetime  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from relightviewer.diffuse.exact import exact_irradiance, exact_irradiance_latlong  # noqa: E402
from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_project  # noqa: E402
from relightviewer.diffuse.sun import split_sun, sun_irradiance  # noqa: E402
from relightviewer.imageio import read_image  # noqa: E402
from relightviewer.lighting import (  # noqa: E402
    TimeOfDay,
    blend_irradiance,
    blend_irradiance_maps,
    blend_probes,
    irradiance_with_sun,
    slerp,
)
from relightviewer.probe.layouts import latlong_directions  # noqa: E402

PROBES = ROOT / ".." / "shared" / "data" / "probes"
SCENE = ROOT / "assets" / "default_scene"


def timed(fn, calls: int, repeat: int):
    """Best-of-``repeat`` median per call: ``(wall s, cpu s)``."""
    walls, cpus = [], []
    for _ in range(repeat):
        w, c = [], []
        for k in range(calls):
            t0, c0 = time.perf_counter(), time.process_time()
            fn(k)
            w.append(time.perf_counter() - t0)
            c.append(time.process_time() - c0)
        walls.append(float(np.median(w)))
        cpus.append(float(np.median(c)))
    return min(walls), min(cpus)


def fmt(seconds: float) -> str:
    return f"{seconds * 1e6:.0f} µs" if seconds < 1e-3 else f"{seconds * 1e3:.2f} ms"


def day_row(label, images, hours, calls, repeat):
    t0 = time.perf_counter()
    day = TimeOfDay(images, hours)
    build = time.perf_counter() - t0
    span = day.end - day.start

    def hour(k):
        return day.start + span * ((k * 0.6180339887) % 1.0)

    at_w, at_c = timed(lambda k: day.at(hour(k)), calls, repeat)
    pr_w, pr_c = timed(lambda k: day.at(hour(k)).probe_latlong, max(10, calls // 10), repeat)
    full = [np.asarray(p, np.float32) for p in images]

    def peer(k):
        i, j, w, _ = day.bracket(hour(k))
        blended = blend_probes(full[i], full[j], w)
        rest, _ = split_sun(blended)
        sh_irradiance_coeffs(sh_project(rest))

    pe_w, pe_c = timed(peer, max(5, calls // 40), repeat)
    print(f"| {label} | {len(day)} | {build:.2f} | {fmt(at_w)} / {fmt(at_c)} | {fmt(pr_w)} / {fmt(pr_c)} | "
          f"{fmt(pe_w)} / {fmt(pe_c)} | {pe_c / max(at_c, 1e-9):.0f}× |")


def day_table(days, calls, repeat):
    print("## 1. Time of day: cost per slider frame\n")
    print("| day | probes | build (s) | `at()` wall / CPU | + `probe_latlong` | peer: blend + split + SH | "
          "peer / `at()` (CPU) |")
    print("|---|---|---|---|---|---|---|")
    for label, (images, hours) in days.items():
        day_row(label, images, hours, calls, repeat)
    print()


def blend_row(label, a, b, repeat):
    w = 0.4
    sa, sb = sh_project(a), sh_project(b)
    ea, eb = exact_irradiance_latlong(a, 32), exact_irradiance_latlong(b, 32)
    t_bc, _ = timed(lambda k: blend_irradiance(sa, sb, w), 50, repeat)
    t_pc, _ = timed(lambda k: sh_project(blend_probes(a, b, w)), 3, repeat)
    t_bm, _ = timed(lambda k: blend_irradiance_maps(ea, eb, w), 20, repeat)
    t_rm, _ = timed(lambda k: exact_irradiance_latlong(blend_probes(a, b, w), 32), 1, repeat)
    direct = exact_irradiance_latlong(blend_probes(a, b, w), 32)
    rel = float(np.abs(blend_irradiance_maps(ea, eb, w) - direct).max() / direct.mean())
    print(f"| {label} | {a.shape[1]}×{a.shape[0]} | {fmt(t_bc)} | {fmt(t_pc)} | {fmt(t_bm)} | {fmt(t_rm)} | "
          f"{rel:.1e} of mean E |")


def blend_table(pairs, repeat):
    print("## 2. Blending diffuse lighting: by linearity vs recomputed from the blend\n")
    print("| probes | size | SH: blend coeffs | SH: project the blend | exact map: blend maps | "
          "exact map: recompute | max diff (exact) |")
    print("|---|---|---|---|---|---|---|")
    for label, (a, b) in pairs.items():
        blend_row(label, a, b, repeat)
    print()


def split_table(named):
    print("## 3. Sun split out vs left in: irradiance on unshadowed planes of every orientation\n")
    print("Max |E − E_exact(full probe)| in % of the mean irradiance; E_exact = full-resolution exact sum.\n")
    print("| probe | sun radius | E_sun / mean E | split (exact remainder + sun), non-grazing | split, grazing plane "
          "| SH2 remainder + sun | SH2 of the full probe |")
    print("|---|---|---|---|---|---|---|")
    for label, ll in named.items():
        rest, sun = split_sun(ll)
        if sun is None:
            print(f"| {label} | no sun | | | | | |")
            continue
        graze = np.cross(sun.direction, [0.0, 1.0, 0.0])
        graze /= np.linalg.norm(graze)
        n = np.concatenate([latlong_directions(16).reshape(-1, 3), graze[None]])
        full = np.concatenate([exact_irradiance_latlong(ll, 16).reshape(-1, 3), exact_irradiance(ll, graze[None])])
        rex = np.concatenate([exact_irradiance_latlong(rest, 16).reshape(-1, 3), exact_irradiance(rest, graze[None])])
        mean = full.mean(axis=0)
        split = np.abs(rex + sun_irradiance(sun, n) - full) / mean
        grazing = np.abs(n @ sun.direction) <= 2 * sun.angular_radius
        sh = np.abs(irradiance_with_sun(sh_irradiance_coeffs(sh_project(rest)), sun, n) - full) / mean
        sh_full = np.abs(irradiance_with_sun(sh_irradiance_coeffs(sh_project(ll)), None, n) - full) / mean
        print(f"| {label} | {math.degrees(sun.angular_radius):.2f}° | {(sun.irradiance / mean).max():.2f} | "
              f"{100 * split[~grazing].max():.3f} % | {100 * split[grazing].max():.2f} % | {100 * sh.max():.2f} % | "
              f"{100 * sh_full.max():.1f} % |")
    print()


def angle_deg(a, b) -> float:
    return math.degrees(math.acos(min(1.0, float(np.dot(a, b)))))


def path_table():
    from relightviewer.synth.sky import solar_direction

    print("## 4. Sun direction between capture times (default scene, 2 h apart)\n")
    day = TimeOfDay.from_scene(SCENE)
    print(f"Fitted path: rate {day.path.rate_deg_per_hour:.3f} °/h, residual {day.path.residual_deg:.3f}° "
          "(the build centres each sun on a 512×256 pixel: ≤ 0.35° off).\n")
    print("| hour | path fit: error vs true sun | great circle: error vs true sun |")
    print("|---|---|---|")
    for h in (9.0, 11.0, 13.0, 15.0):
        s = day.at(h)
        i, j, w = s.lower, s.upper, s.weight
        gc = slerp(day.suns[i].direction, day.suns[j].direction, w)
        t = solar_direction(h)
        print(f"| {h:g} | {angle_deg(s.sun.direction, t):.3f}° | {angle_deg(gc, t):.3f}° |")
    print("\n(The default day is the equinox, whose solar path *is* a great circle; "
          "`tests/lighting/test_lighting_timeofday.py` checks the June solstice, where the great circle "
          "is > 0.1° off and the fitted path < 1e-5°.)\n")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--calls", type=int, default=400)
    args = parser.parse_args(argv)
    print(f"# Lighting benchmark\n\n{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, Python {platform.python_version()}, "
          f"numpy {np.__version__}, load average {os.getloadavg()[0]:.1f}, one BLAS thread\n")

    days = {}
    hours = [8.0, 10.0, 12.0, 14.0, 16.0]
    days["default scene (512×256)"] = ([read_image(SCENE / f"sky_{int(h):02d}00.hdr") for h in hours], hours)
    shared = PROBES.is_dir()
    if shared:
        names = ["kiara_1_dawn_1k", "rooitou_park_1k", "immenstadter_horn_1k", "venice_sunset_1k"]
        days["4 shared 1k probes (1024×512)"] = ([read_image(PROBES / f"{n}.hdr") for n in names], [7, 10, 13, 17])
    day_table(days, args.calls, args.repeat)

    pairs = {"default noon + overcast": (read_image(SCENE / "sky_1200.hdr"), read_image(SCENE / "sky_overcast.hdr"))}
    if shared:
        pairs["rooitou_park + forest_slope"] = (read_image(PROBES / "rooitou_park_1k.hdr"),
                                                read_image(PROBES / "forest_slope_1k.hdr"))
    blend_table(pairs, args.repeat)

    named = {f"default sky_{h}": read_image(SCENE / f"sky_{h}.hdr") for h in ("0800", "1200")}
    if shared:
        for n in ("rooitou_park_1k", "immenstadter_horn_1k"):
            named[n] = read_image(PROBES / f"{n}.hdr")
    split_table(named)
    path_table()
    return 0


if __name__ == "__main__":
    sys.exit(main())
