"""Diffuse-probe benchmark: speed and accuracy of SH orders 1–4 (with/without windows), the
exact method on downsampled sources, and auto — each against the full-resolution exact sum of
the same probe, in the same run.

    .venv/bin/python benchmarks/bench_diffuse.py                  # all shared probes, 256x128 and 1024x512
    .venv/bin/python benchmarks/bench_diffuse.py --sizes 256 --repeat 1 --probes rooitou
    .venv/bin/python benchmarks/bench_diffuse.py --layouts               # whole processes, any layout
    .venv/bin/python benchmarks/bench_diffuse.py --layouts --baseline REV  # + the same runs at REV

``--layouts`` times whole ``relightviewer probe diffuse`` processes (start-up, reading, the
method, writing) on one shared probe made into a 640² angular map, a 640² mirror ball, a
horizontal cross of 261² faces (408,726 texels) and the 896×448 lat-long of about the same pixel
count (401,408; 640² = 409,600), for ``--method sh``, ``auto`` and ``exact``: the goal of issue
#17 is ≤ 1.5× the lat-long's time per layout.  Errors are against the exact irradiance of the
original 1024×512 probe (so they include the loss of making the layout).  ``--baseline REV``
runs the same commands on ``git archive REV`` in a temporary folder (the old path: convert to a
lat-long first).

``--large [--keep DIR] [--baseline REV]`` times whole processes on large probes made here (the
sky and sun of ``bench_memory.py``): a 4096² angular map and mirror ball, a cube of 1672² faces
(six face files, 16.77 M texels) and its horizontal cross, against lat-longs of the disk's pixel
count (5120×2560, 13.1 M), of the square's (5760×2880, 16.6 M; 5792×2896 would be closer but
its height has no divisor near auto's 64 rows) and of the cross file's (8192×4096, 33.5 M),
under ``/usr/bin/time`` with one BLAS thread and ``RELIGHTVIEWER_MEMORY_LIMIT=4G``, runs of every
input and tree alternated (``--repeat`` rounds, median and min of the CPU time user + sys).

Output map: lat-long 128×64 (``--out-size 64``).  Errors are relative to the mean irradiance of
the reference map, per channel, then the mean / max over pixels and channels.  Times are the
best of ``--repeat`` runs (wall clock, the machine is shared), including every step a caller
pays (projection, patch building, measurement for auto); CPU time (process time, one BLAS
thread) is also given because the project's 2-core box is shared and wall time there depends
on the neighbours.  "vs exact" is the CPU speed-up over the full-resolution exact sum (FFT
path), the peer every method is measured against.
"""

from __future__ import annotations

import os

# One BLAS thread (set before numpy loads): the numbers then measure the method, not how many
# idle cores the shared box happens to have.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from datetime import UTC, datetime  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from relightviewer.diffuse import compute_irradiance  # noqa: E402
from relightviewer.diffuse.exact import box_downsample_latlong, exact_irradiance_map  # noqa: E402
from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_min_value, sh_project  # noqa: E402
from relightviewer.imageio import read_image  # noqa: E402

PROBES = ROOT / ".." / "shared" / "data" / "probes"


def best_time(fn, repeat):
    """``(best wall s, best CPU s, result)`` over ``repeat`` runs."""
    wall, cpu, out = np.inf, np.inf, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu, out


def errors(e, ref):
    r = np.abs(e.astype(np.float64) - ref) / ref.reshape(-1, 3).mean(axis=0)
    return 100 * float(r.mean()), 100 * float(r.max())


def bench_probe(probe, out_size, repeat):
    """Rows ``(method, wall ms, cpu ms, speed-up (cpu), mean %, max %, note)`` for one probe."""
    t_ref, c_ref, ref = best_time(lambda: exact_irradiance_map(probe, "latlong", out_size), 1)
    ref = ref.astype(np.float64)
    rows = [("exact, full source (reference)", t_ref, c_ref, 0.0, 0.0, "FFT path")]
    for order in (1, 2, 3, 4):
        for window in (None, "hann", "dering"):
            t, c, res = best_time(lambda o=order, w=window: compute_irradiance(probe, "sh", size=out_size, order=o,
                                                                                 window=w), repeat)
            low = sh_min_value(sh_irradiance_coeffs(sh_project(probe, order), window)).min()
            note = f"series min {low / ref.mean():+.3f}·mean" if low < 0 else ""
            rows.append((f"sh order {order}, window {window or 'none'}", t, c, *errors(res.map, ref), note))
    for src in (32, 64):
        t, c, res = best_time(lambda s=src: compute_irradiance(probe, "exact", size=out_size, source_height=s),
                              repeat)
        rows.append((f"exact, source {2 * src}x{src}", t, c, *errors(res.map, ref), "direct sum"))
    t, c, res = best_time(lambda: compute_irradiance(probe, "auto", size=out_size), repeat)
    chosen = res.choice
    label = [k.label for k in chosen.candidates
             if (k.method, k.order, k.source_height) == (chosen.method, chosen.order, chosen.source_height)][0]
    rows.append(("auto (tolerance 1 %)", t, c, *errors(res.map, ref), f"chose {label}"))
    return [(m, 1e3 * t, 1e3 * c, c_ref / max(c, 1e-9), mean, mx, note) for m, t, c, mean, mx, note in rows]


LAYOUT_INPUTS = (  # (name, layout, convert size)
    ("latlong 896x448", "latlong", 448),
    ("angular 640x640", "angular", 640),
    ("mirrorball 640x640", "mirrorball", 640),
    ("cross-h 1044x783 (261² faces)", "cross-h", 261),
)


def _child_run(cmd, env, cwd):
    """``(wall s, child CPU s)`` of one process."""
    import resource
    import subprocess

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def bench_layouts(args) -> int:
    """Whole ``probe diffuse`` processes per input layout (see the module docstring)."""
    import shutil
    import subprocess
    import tempfile

    from relightviewer.diffuse.exact import exact_irradiance_map
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import write_probe

    src_path = sorted(p for p in PROBES.glob("*.hdr") if (args.probes or "rooitou") in p.stem)[0]
    full = read_image(src_path)
    truth = exact_irradiance_map(full, "latlong", args.out_size).astype(np.float64)
    tmp = Path(tempfile.mkdtemp(prefix="bench_diffuse_"))
    trees = [("this tree", ROOT)]
    if args.baseline:
        old = tmp / "baseline"
        old.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        trees.append((f"baseline {args.baseline}", old))
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    print(f"# probe diffuse as whole processes, per input layout\n\n{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, "
          f"{platform.processor() or platform.machine()}, numpy {np.__version__}, load average "
          f"{os.getloadavg()[0]:.1f}; {src_path.stem} made into each layout; output "
          f"{2 * args.out_size}x{args.out_size} lat-long; best of {args.repeat} (wall and child CPU), one BLAS "
          f"thread.\n")
    files = []
    for name, layout, size in LAYOUT_INPUTS:
        img = convert_probe(full, "latlong", layout, size=size)
        path = tmp / f"probe_{layout}.exr"
        write_probe(path, img, layout)
        files.append((name, layout, path))
    rows = []
    for method in ("sh", "auto", "exact"):
        for tree_name, tree in trees:
            base_wall = base_cpu = None
            for name, layout, path in files:
                out = tmp / f"e_{method}_{layout}.exr"
                cmd = [sys.executable, "-m", "relightviewer", "probe", "diffuse", str(path), "--from", layout,
                       "--method", method, "--size", str(args.out_size), "-q", "-o", str(out)]
                times = [_child_run(cmd, dict(env, PYTHONPATH=str(tree)), tree) for _ in range(args.repeat)]
                wall, cpu = min(t[0] for t in times), min(t[1] for t in times)
                e = read_image(out).astype(np.float64)
                rel = np.abs(e - truth) / truth.reshape(-1, 3).mean(axis=0)
                if layout == "latlong":
                    base_wall, base_cpu = wall, cpu
                rows.append((method, tree_name, name, wall, cpu, wall / base_wall, cpu / base_cpu,
                             100 * rel.mean(), 100 * rel.max()))
    print("| method | code | input | wall s | CPU s | wall / lat-long | CPU / lat-long | mean err % | max err % |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for m, tree_name, name, wall, cpu, rw, rc, mean, mx in rows:
        print(f"| {m} | {tree_name} | {name} | {wall:.2f} | {cpu:.2f} | {rw:.2f}x | {rc:.2f}x | {mean:.3f} | "
              f"{mx:.3f} |")
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


LARGE_INPUTS = (  # (name, file stem, --from, pixels)
    ("latlong 5120x2560", "ll2560", "latlong", 5120 * 2560),
    ("latlong 5760x2880", "ll2880", "latlong", 5760 * 2880),
    ("latlong 8192x4096", "ll4096", "latlong", 8192 * 4096),
    ("angular 4096²", "ang4096", "angular", 4096 * 4096),
    ("mirrorball 4096²", "mb4096", "mirrorball", 4096 * 4096),
    ("faces 6 x 1672²", "faces1672_px", "faces", 6 * 1672 * 1672),
    ("cross-h 6688x5016 (1672² faces)", "crossh1672", "cross-h", 6688 * 5016),
)


def make_large(folder: Path) -> None:
    """The probes of ``--large`` in ``folder`` (kept when they exist): RGBE files, band by band."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_memory import disk_bands, latlong_bands, sky

    from relightviewer.imageio.rgbe import write_rgbe_bands
    from relightviewer.probe import layouts as L
    from relightviewer.probe.convert import cube_to_layout
    from relightviewer.probe.io import write_probe

    def ball_bands(n, rows=256):
        c = 2.0 * (np.arange(n) + 0.5) / n - 1.0
        for y in range(0, n, rows):
            a, b = np.broadcast_arrays(c[None, :], -c[y : y + min(rows, n - y), None])
            out = sky(L._disk_ab_to_direction("mirrorball", a, b), y)
            out[a * a + b * b > 1.0] = 0.0
            yield out

    folder.mkdir(parents=True, exist_ok=True)
    for h in (2560, 2880, 4096):
        if not (folder / f"ll{h}.hdr").exists():
            write_rgbe_bands(folder / f"ll{h}.hdr", h, 2 * h, latlong_bands(h))
    if not (folder / "ang4096.hdr").exists():
        write_rgbe_bands(folder / "ang4096.hdr", 4096, 4096, disk_bands(4096))
    if not (folder / "mb4096.hdr").exists():
        write_rgbe_bands(folder / "mb4096.hdr", 4096, 4096, ball_bands(4096))
    if not (folder / "crossh1672.hdr").exists():
        d = L.cube_directions(1672)
        cube = np.stack([sky(d[f], f) for f in range(6)])
        del d
        write_probe(folder / "faces1672.hdr", cube, "faces")
        cross = cube_to_layout(cube, "cross-h")
        write_rgbe_bands(folder / "crossh1672.hdr", cross.shape[0], cross.shape[1], [cross])


def bench_large(args) -> int:
    """Paired whole processes on the large probes (see the module docstring)."""
    import shutil
    import subprocess
    import tempfile

    folder = args.keep or Path(tempfile.mkdtemp(prefix="bench_diffuse_large_"))
    make_large(folder)
    trees = [("this tree", ROOT)]
    if args.baseline:
        old = folder / f"baseline_{args.baseline}"
        if not old.exists():
            old.mkdir()
            archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline], check=True,
                                     capture_output=True).stdout
            subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        trees.append((f"baseline {args.baseline}", old))
    methods = args.methods.split(",")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", RELIGHTVIEWER_MEMORY_LIMIT="4G")
    times: dict = {}
    for rnd in range(args.repeat):
        for method in methods:
            for _, stem, layout, _ in LARGE_INPUTS:
                for tree_name, tree in (trees if rnd % 2 == 0 else trees[::-1]):
                    out = folder / f"e_{stem}_{method}.exr"
                    cmd = ["/usr/bin/time", "-f", "%e %U %S %M", sys.executable, "-m", "relightviewer", "probe",
                           "diffuse", "-q", str(folder / f"{stem}.hdr"), "--from", layout, "--method", method,
                           "-o", str(out)]
                    # cwd: not the checkout, whose package ``-m`` would import before PYTHONPATH's
                    p = subprocess.run(cmd, env=dict(env, PYTHONPATH=str(tree)), cwd=tempfile.gettempdir(),
                                       capture_output=True, text=True, check=True)
                    wall, user, system, rss = p.stderr.split()[-4:]
                    times.setdefault((method, tree_name, stem), []).append(
                        (float(wall), float(user) + float(system), int(rss)))
    print(f"# probe diffuse on large probes, whole processes\n\n{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, "
          f"{platform.processor() or platform.machine()}, numpy {np.__version__}, load average "
          f"{os.getloadavg()[0]:.1f} at the end; {args.repeat} rounds alternated; CPU = user + sys; ratios of "
          f"medians.\n")
    print("| method | code | input | pixels | wall s (median) | CPU s (median, min) | CPU / 5120x2560 | "
          "CPU / 5760x2880 | CPU / 8192x4096 | peak RSS MB |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for method in methods:
        for tree_name, _ in trees:
            med = {stem: statistics.median(c for _, c, _ in times[(method, tree_name, stem)])
                   for _, stem, _, _ in LARGE_INPUTS}
            for name, stem, _, px in LARGE_INPUTS:
                t = times[(method, tree_name, stem)]
                cpu = [c for _, c, _ in t]
                wall = statistics.median(w for w, _, _ in t)
                print(f"| {method} | {tree_name} | {name} | {px / 1e6:.1f} M | {wall:.2f} "
                      f"| {med[stem]:.2f}, {min(cpu):.2f} | {med[stem] / med['ll2560']:.2f}x | "
                      f"{med[stem] / med['ll2880']:.2f}x | {med[stem] / med['ll4096']:.2f}x | "
                      f"{max(r for _, _, r in t) / 1024:.0f} |")
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--layouts", action="store_true", help="whole processes per input layout (issue #17)")
    ap.add_argument("--large", action="store_true", help="whole processes on 4096² disks, 1672² cubes (issue #17)")
    ap.add_argument("--keep", type=Path, help="--large: make/keep the probes in this folder")
    ap.add_argument("--methods", default="auto,sh", help="--large: methods (comma list)")
    ap.add_argument("--baseline", metavar="REV", help="--layouts, --large: also run git revision REV")
    ap.add_argument("--sizes", default="256,1024", help="probe widths to test (comma list; 1024 = the files)")
    ap.add_argument("--out-size", type=int, default=64, help="output lat-long height (default 64: 128x64)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--probes", default="", help="substring filter on probe names")
    args = ap.parse_args(argv)
    if args.layouts:
        return bench_layouts(args)
    if args.large:
        return bench_large(args)
    files = sorted(p for p in PROBES.glob("*.hdr") if args.probes in p.stem)
    if not files:
        print(f"no probes found in {PROBES}")
        return 1
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"# Diffuse probes: speed and accuracy\n\n{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, "
          f"{platform.processor() or platform.machine()}, numpy {np.__version__}, "
          f"output {2 * args.out_size}x{args.out_size} lat-long, best of {args.repeat}, one BLAS thread.\n")
    summary = []
    for width in sizes:
        for path in files:
            full = read_image(path)
            factor = full.shape[1] // width
            probe = box_downsample_latlong(full, factor) if factor > 1 else full
            rows = bench_probe(probe, args.out_size, args.repeat)
            print(f"## {path.stem} at {probe.shape[1]}x{probe.shape[0]} (peak radiance {probe.max():.0f})\n")
            print("| method | wall ms | CPU ms | vs exact (CPU) | mean err % | max err % | note |")
            print("|---|---:|---:|---:|---:|---:|---|")
            for m, ms, cpu, sp, mean, mx, note in rows:
                sp_text = "1" if m.startswith("exact, full") else (f"{sp:.0f}x" if sp >= 10 else f"{sp:.2g}x")
                print(f"| {m} | {ms:.1f} | {cpu:.1f} | {sp_text} | {mean:.3f} | {mx:.3f} | {note} |")
            print()
            sh2 = [r for r in rows if r[0] == "sh order 2, window none"][0]
            summary.append((path.stem, f"{probe.shape[1]}x{probe.shape[0]}", rows[0], sh2, rows[-1]))
    print("## Summary (goals: SH order 2 of a 1024x512 probe into 128x64 < 50 ms; auto within 0.1 % of exact "
          "(mean) in < 100 ms)\n")
    print("| probe | size | exact CPU ms | SH2 CPU ms | SH2 mean % | SH2 max % | auto wall ms | auto CPU ms "
          "| auto mean % | auto max % | auto chose |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for name, size, ex, sh2, auto in summary:
        print(f"| {name} | {size} | {ex[2]:.0f} | {sh2[2]:.1f} | {sh2[4]:.2f} | {sh2[5]:.2f} | {auto[1]:.1f} | "
              f"{auto[2]:.1f} | {auto[4]:.3f} | {auto[5]:.3f} | {auto[6].removeprefix('chose ')} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
