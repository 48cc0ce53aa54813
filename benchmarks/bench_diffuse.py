"""Diffuse-probe benchmark: speed and accuracy of SH orders 1–4 (with/without windows), the
exact method on downsampled sources, and auto — each against the full-resolution exact sum of
the same probe, in the same run.

    .venv/bin/python benchmarks/bench_diffuse.py                  # all shared probes, 256x128 and 1024x512
    .venv/bin/python benchmarks/bench_diffuse.py --sizes 256 --repeat 1 --probes rooitou

Output map: lat-long 128×64 (``--out-size 64``).  Errors are relative to the mean irradiance of
the reference map, per channel, then the mean / max over pixels and channels.  Times are the
best of ``--repeat`` runs (wall clock, the machine is shared), including every step a caller
pays (projection, patch building, measurement for auto).  "vs exact" is the speed-up over the
full-resolution exact sum (FFT path), the peer every method is measured against.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from relightviewer.diffuse import compute_irradiance  # noqa: E402
from relightviewer.diffuse.exact import box_downsample_latlong, exact_irradiance_map  # noqa: E402
from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_min_value, sh_project  # noqa: E402
from relightviewer.imageio import read_image  # noqa: E402

PROBES = ROOT / ".." / "shared" / "data" / "probes"


def best_time(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def errors(e, ref):
    r = np.abs(e.astype(np.float64) - ref) / ref.reshape(-1, 3).mean(axis=0)
    return 100 * float(r.mean()), 100 * float(r.max())


def bench_probe(name, probe, out_size, repeat):
    """Rows ``(method, ms, speedup, mean %, max %, note)`` for one probe at its size."""
    t_ref, ref = best_time(lambda: exact_irradiance_map(probe, "latlong", out_size), 1)
    ref = ref.astype(np.float64)
    rows = [("exact, full source (reference)", t_ref, 0.0, 0.0, "FFT path")]
    for order in (1, 2, 3, 4):
        for window in (None, "hann", "dering"):
            t, res = best_time(lambda o=order, w=window: compute_irradiance(probe, "sh", size=out_size, order=o,
                                                                              window=w), repeat)
            low = sh_min_value(sh_irradiance_coeffs(sh_project(probe, order), window)).min()
            note = f"series min {low / ref.mean():+.3f}·mean" if low < 0 else ""
            rows.append((f"sh order {order}, window {window or 'none'}", t, *errors(res.map, ref), note))
    for src in (32, 64):
        t, res = best_time(lambda s=src: compute_irradiance(probe, "exact", size=out_size, source_height=s), repeat)
        rows.append((f"exact, source {2 * src}x{src}", t, *errors(res.map, ref), "direct sum"))
    t, res = best_time(lambda: compute_irradiance(probe, "auto", size=out_size), repeat)
    chosen = res.choice
    label = [c.label for c in chosen.candidates
             if (c.method, c.order, c.source_height) == (chosen.method, chosen.order, chosen.source_height)][0]
    rows.append(("auto (tolerance 1 %)", t, *errors(res.map, ref), f"chose {label}"))
    return [(m, 1e3 * t, t_ref / t if t > 0 else np.inf, mean, mx, note) for m, t, mean, mx, note in rows], res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="256,1024", help="probe widths to test (comma list; 1024 = the files)")
    ap.add_argument("--out-size", type=int, default=64, help="output lat-long height (default 64: 128x64)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--probes", default="", help="substring filter on probe names")
    args = ap.parse_args(argv)
    files = sorted(p for p in PROBES.glob("*.hdr") if args.probes in p.stem)
    if not files:
        print(f"no probes found in {PROBES}")
        return 1
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"# Diffuse probes: speed and accuracy\n\n{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, "
          f"{platform.processor() or platform.machine()}, numpy {np.__version__}, "
          f"output {2 * args.out_size}x{args.out_size} lat-long, best of {args.repeat}.\n")
    summary = []
    for width in sizes:
        for path in files:
            full = read_image(path)
            factor = full.shape[1] // width
            probe = box_downsample_latlong(full, factor) if factor > 1 else full
            rows, auto = bench_probe(path.stem, probe, args.out_size, args.repeat)
            print(f"## {path.stem} at {probe.shape[1]}x{probe.shape[0]} (peak radiance {probe.max():.0f})\n")
            print("| method | ms | vs exact | mean err % | max err % | note |")
            print("|---|---:|---:|---:|---:|---|")
            for m, ms, sp, mean, mx, note in rows:
                sp_text = "1" if m.startswith("exact, full") else f"{sp:.0f}x"
                print(f"| {m} | {ms:.1f} | {sp_text} | {mean:.3f} | {mx:.3f} | {note} |")
            print()
            sh2 = [r for r in rows if r[0] == "sh order 2, window none"][0]
            summary.append((path.stem, f"{probe.shape[1]}x{probe.shape[0]}", sh2, rows[-1]))
    print("## Summary (goals: SH order 2 of a 1024x512 probe into 128x64 < 50 ms; auto within 0.1 % of exact "
          "(mean) in < 100 ms)\n")
    print("| probe | size | SH2 ms | SH2 mean % | SH2 max % | auto ms | auto mean % | auto max % | auto chose |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---|")
    for name, size, sh2, auto in summary:
        print(f"| {name} | {size} | {sh2[1]:.1f} | {sh2[3]:.2f} | {sh2[4]:.2f} | {auto[1]:.1f} | {auto[3]:.3f} | "
              f"{auto[4]:.3f} | {auto[5].removeprefix('chose ')} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
