"""Benchmark of the default-scene build: step times and the end-to-end accuracy of the chains.

Prints markdown tables:

1. build step times (`relightviewer assets build`, one run each);
2. reflectance from the rendered day of the south wall: Weiss 2001 against the naive
   per-pixel median / max baselines (the peers) on the same inputs, and Weiss on richer inputs
   (more days, more overcast frames), against the known albedo;
3. radiance map from the bracket: Debevec 1997 against Robertson 2003 (the peer), and the
   bracket's size, against the directly rendered radiance;
4. the wall renderer's sky-integration knob (``sky_rows``) against a fine reference.

Usage: ``.venv/bin/python benchmarks/bench_assets.py [--quick]``
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from relightviewer.hdr import merge_exposures
from relightviewer.hdr.synthetic import bracket_times, make_stack
from relightviewer.intrinsic import estimate_reflectance, rectify
from relightviewer.synth.build import STEPS, BuildConfig, build_assets, reflectance_errors, sky_model
from relightviewer.synth.building import BuildingSpec, facades
from relightviewer.synth.sky import CIEOvercastSky, PreethamSky, snap_to_latlong, solar_direction
from relightviewer.synth.textures import site_trees
from relightviewer.synth.wallday import WallRenderer, perspective_photo


def _t(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def bench_steps() -> None:
    print("## Build steps (`build_assets`, one run each)\n")
    print("| step | seconds |")
    print("|---|---:|")
    total = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for step in STEPS:
            _, dt = _t(lambda s=step: build_assets(tmp, steps=(s,)))
            total += dt
            print(f"| {step} | {dt:.2f} |")
    print(f"| **total** | **{total:.2f}** |\n")


def _skies(days, hours, overcast: int):
    skies = []
    for day in days:
        for h in hours:
            sun = solar_direction(h, day)
            if sun[1] > np.sin(np.radians(3.0)):
                skies.append(PreethamSky(sun=snap_to_latlong(sun, 256), day_of_year=day))
    for alt in np.linspace(20.0, 60.0, overcast) if overcast > 1 else [53.0] * overcast:
        skies.append(CIEOvercastSky(solar_altitude_deg=float(alt)))
    return skies


def bench_reflectance(quick: bool) -> None:
    config = BuildConfig()
    spec = BuildingSpec()
    south = facades(spec)[0]
    renderer = WallRenderer(south, spec, config.pixel_size, trees=site_trees(spec))
    bare = WallRenderer(south, spec, config.pixel_size)
    regions = {"wall_plane": renderer.height == 0}
    hours = config.day_hours
    variants = [
        ("default: equinox clear day (9 h) + 1 overcast, tree shadows", _skies([80], hours, 1), renderer),
        ("the same without tree shadows", _skies([80], hours, 1), bare),
        ("equinox clear day only (9 h), tree shadows", _skies([80], hours, 0), renderer),
    ]
    if not quick:
        variants += [
            ("3 clear days (equinox, solstices) + 3 overcast, tree shadows", _skies([80, 172, 355], hours, 3),
             renderer),
            ("equinox clear day + 9 overcast frames, tree shadows", _skies([80], hours, 9), renderer),
            ("default, photographed 1600×800 from 41 m, 17° off-axis, and rectified", _skies([80], hours, 1), None),
        ]
    print("## Reflectance of the south wall against the known albedo\n")
    print("Errors after one scale per channel (the estimate's unknown); LMSE of Grosse et al. 2009.\n")
    print("| inputs | method | images | LMSE | median rel. error | p95 | wall plane median | seconds | time ratio |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for label, skies, rend in variants:
        images = [] if rend is None else [rend.render(s) for s in skies]
        if rend is None:  # photographed in perspective, then rectified by the project's rectify
            images = []
            for sky in skies:
                ortho = renderer.render(sky)
                photo, corners = perspective_photo(ortho, south, config.pixel_size, np.array([-12.0, 1.7, 45.0]),
                                                   size=(1600, 800), fov_deg=60)
                images.append(rectify(photo, corners, (ortho.shape[1], ortho.shape[0])))
        methods = ("weiss2001", "median", "max") if "3 clear" not in label and "9 overcast" not in label else (
            "weiss2001",)
        if rend is None:
            methods = ("weiss2001", "median")
        base = None
        for method in methods:
            res, dt = _t(lambda m=method, i=images: estimate_reflectance(i, method=m, keep_images=False))
            base = base or dt
            e = reflectance_errors(renderer.albedo, res.reflectance, regions)
            print(f"| {label} | {method} | {len(images)} | {e['lmse']:.4f} | {100 * e['relative_median']:.1f} % | "
                  f"{100 * e['relative_p95']:.1f} % | {100 * e['wall_plane']['relative_median']:.1f} % | "
                  f"{dt:.2f} | {dt / base:.2f} |")
    print()


def bench_radiance() -> None:
    config = BuildConfig()
    spec = BuildingSpec()
    renderer = WallRenderer(facades(spec)[0], spec, config.pixel_size)
    truth = renderer.render(sky_model(config, config.bracket_hour)).astype(np.float64)
    print(f"## Radiance map of the south wall at {config.bracket_hour:g} h against the rendered truth\n")
    print("Synthetic camera: gamma response, 1 % shot noise, 8 bit; the merge is scaled by one factor (median).\n")
    print("| bracket | method | median rel. error | p95 | seconds | time ratio |")
    print("|---|---|---:|---:|---:|---:|")
    for n, stops in ((7, 2.0), (5, 2.0), (9, 1.0)):
        times = bracket_times(truth, n, stops=stops)
        stack = make_stack(truth, times, curve=config.bracket_curve, seed=config.bracket_seed)
        base = None
        for method in ("debevec1997", "robertson2003"):
            res, dt = _t(lambda m=method, st=stack: merge_exposures(st.codes, st.times, method=m))
            base = base or dt
            rad = res.radiance.astype(np.float64)
            rad *= np.median(truth[..., 1]) / np.median(rad[..., 1])
            rel = np.abs(rad - truth) / truth
            print(f"| {n} × {stops:g} stops | {method} | {100 * np.median(rel):.2f} % | "
                  f"{100 * np.percentile(rel, 95):.2f} % | {dt:.2f} | {dt / base:.2f} |")
    print()


def bench_renderer() -> None:
    spec = BuildingSpec()
    east = facades(spec)[1]
    skies = [sky_model(BuildConfig(), 9.0), sky_model(BuildConfig(), None)]
    ref = WallRenderer(east, spec, 0.05, sky_rows=32, cell_samples=6)
    ref_e = [ref.irradiance(s) for s in skies]
    print("## Wall renderer: sky partition vs a 32-row reference (east wall, 9 h clear and overcast)\n")
    print("| sky_rows | cells facing the wall | first render s (visibility) | next render s | max rel. error | "
          "p99 rel. error | mean rel. error |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for rows in (8, 12, 16, 24):
        r = WallRenderer(east, spec, 0.05, sky_rows=rows, cell_samples=6)
        e0, t0 = _t(lambda r=r: r.irradiance(skies[0]))
        e1, t1 = _t(lambda r=r: r.irradiance(skies[1]))
        errs = [np.abs(e - f) / f for e, f in zip((e0, e1), ref_e)]
        cells = len(r._cell_dirs)
        p99 = max(np.percentile(x, 99) for x in errs)
        print(f"| {rows} | {cells} | {t0:.2f} | {t1:.2f} | {100 * max(x.max() for x in errs):.2f} % | "
              f"{100 * p99:.2f} % | {100 * np.mean([x.mean() for x in errs]):.3f} % |")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer input variants")
    args = parser.parse_args()
    print("# Default-scene assets benchmark\n")
    bench_steps()
    bench_reflectance(args.quick)
    bench_radiance()
    bench_renderer()


if __name__ == "__main__":
    main()
