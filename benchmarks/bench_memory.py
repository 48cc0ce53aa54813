"""Peak memory of whole ``probe convert`` / ``probe diffuse`` / ``probe sun`` processes on a
16384×8192 lat-long probe (RGBE and half EXR) and a 4096² angular map (issue #17: "a 16384×8192
probe through convert, diffuse and sun in ≤ 2 GB"; issue #14: peak memory O(input + output)).

The probes are made here, band by band with the project's banded writers (a smooth sky, a
sun of 0.27° at 5·10⁴, 2 % sensor-like noise so the files compress like photographs and not
like a decompression bomb), in a temporary folder that is deleted afterwards.  Each command
runs as its own process under ``nice``, one at a time; its peak RSS is the kernel's
``ru_maxrss`` of the child (what ``/usr/bin/time -f %M`` prints), wall time around it.

Run: ``.venv/bin/python benchmarks/bench_memory.py [--keep DIR] [--only NAME ...]
[--code DIR]`` (``--code`` runs another checkout's package, e.g. an exported older commit,
on the same files: the before column).  Prints a markdown table.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from relightviewer.imageio.exr import write_exr_bands  # noqa: E402
from relightviewer.imageio.rgbe import write_rgbe_bands  # noqa: E402
from relightviewer.probe import layouts as L  # noqa: E402

SUN = np.array([np.cos(np.radians(30)) * np.sin(np.radians(40)), np.sin(np.radians(30)),
                -np.cos(np.radians(30)) * np.cos(np.radians(40))])  # fmt: skip
SUN_COS = np.cos(np.radians(0.27))


def sky(d: np.ndarray, seed: int) -> np.ndarray:
    """Radiance ``(..., 3) float32`` of the test sky along unit directions ``d``."""
    up = d[..., 1]
    base = np.where(up > 0, 0.3 + 0.7 * up, 0.15 + 0.05 * up)
    glow = 2.0 * np.exp(8.0 * (d @ SUN - 1.0))
    lum = (base + glow).astype(np.float32)
    out = np.empty(d.shape[:-1] + (3,), np.float32)
    for c, tint in enumerate((0.8, 0.9, 1.1)):
        out[..., c] = lum * tint
    out *= 1.0 + 0.02 * np.random.default_rng(seed).standard_normal(out.shape, dtype=np.float32)
    out[(d @ SUN) > SUN_COS] = 5e4
    return out


def latlong_bands(h: int, rows: int = 256):
    w = 2 * h
    for y in range(0, h, rows):
        k = min(rows, h - y)
        theta = np.pi * (np.arange(y, y + k) + 0.5) / h
        phi = 2 * np.pi * ((np.arange(w) + 0.5) / w - 0.5)
        st = np.sin(theta)[:, None]
        d = np.stack(np.broadcast_arrays(st * np.sin(phi), np.cos(theta)[:, None], -st * np.cos(phi)), axis=-1)
        yield sky(d, y)


def disk_bands(n: int, rows: int = 256):
    c = 2.0 * (np.arange(n) + 0.5) / n - 1.0
    for y in range(0, n, rows):
        k = min(rows, n - y)
        a, b = np.broadcast_arrays(c[None, :], -c[y : y + k, None])
        d = L._disk_ab_to_direction("angular", a, b)
        out = sky(d, y)
        out[a * a + b * b > 1.0] = 0.0
        yield out


def face_bands(n: int, face: int, rows: int = 256):
    basis = L.cube_face_basis()[face]
    c = 2.0 * (np.arange(n) + 0.5) / n - 1.0
    for y in range(0, n, rows):
        k = min(rows, n - y)
        sc, tc = np.broadcast_arrays(c[None, :, None], c[y : y + k, None, None])
        d = basis[0] + sc * basis[1] + tc * basis[2]
        yield sky(d / np.linalg.norm(d, axis=-1, keepdims=True), 7 * face + y)


def make_probes(folder: Path, height: int, disk: int) -> dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    files = {"hdr": folder / f"sky{height}.hdr", "exr": folder / f"sky{height}.exr",
             "angular": folder / f"angular{disk}.hdr", "faces": folder / f"faces{height // 2}_px.hdr"}  # fmt: skip
    if not files["hdr"].exists():
        write_rgbe_bands(files["hdr"], height, 2 * height, latlong_bands(height))
    if not files["exr"].exists():
        write_exr_bands(files["exr"], height, 2 * height, latlong_bands(height), half=True, envmap="latlong")
    if not files["angular"].exists():
        write_rgbe_bands(files["angular"], disk, disk, disk_bands(disk))
    n = height // 2  # six faces with the lat-long's resolution
    for f, name in enumerate(L.FACE_FILE_SUFFIXES):
        q = folder / f"faces{n}_{name}.hdr"
        if not q.exists():
            write_rgbe_bands(q, n, n, face_bands(n, f))
    return files


def cases(files: dict[str, Path], out: Path) -> list[tuple[str, list[str]]]:
    hdr, exr, ang, faces = (str(files[k]) for k in ("hdr", "exr", "angular", "faces"))
    return [
        ("convert-faces", ["probe", "convert", hdr, "--to", "faces", "-o", f"{out}/f.hdr"]),
        ("convert-cross-exr", ["probe", "convert", exr, "--to", "cross-v", "--half", "-o", f"{out}/c.exr"]),
        ("convert-ll2k", ["probe", "convert", hdr, "--to", "latlong", "--size", "2048", "-o", f"{out}/ll.hdr"]),
        ("convert-angular", ["probe", "convert", ang, "--to", "latlong", "-o", f"{out}/ang_ll.hdr"]),
        # outputs made whole before 2026-12-21's streaming of 8-bit, tagged-EXR and PFM files
        ("convert-png", ["probe", "convert", hdr, "--to", "latlong", "-o", f"{out}/ll.png"]),
        ("convert-png-rot", ["probe", "convert", hdr, "--to", "latlong", "--rotate", "90,0,0", "-o", f"{out}/llr.png"]),
        ("convert-jpg", ["probe", "convert", hdr, "--to", "latlong", "-o", f"{out}/ll.jpg"]),
        ("convert-cross-png", ["probe", "convert", hdr, "--to", "cross-v", "-o", f"{out}/c.png"]),
        ("convert-faces-jpg", ["probe", "convert", exr, "--to", "faces", "--exposure", "-1", "-o", f"{out}/f.jpg"]),
        ("convert-exr-ll", ["probe", "convert", hdr, "--to", "latlong", "-o", f"{out}/ll.exr"]),
        ("convert-exr-exr", ["probe", "convert", exr, "--to", "latlong", "--half", "-o", f"{out}/ll2.exr"]),
        ("convert-pfm", ["probe", "convert", hdr, "--to", "latlong", "-o", f"{out}/ll.pfm"]),
        ("convert-cube-src", ["probe", "convert", faces, "--to", "latlong", "-o", f"{out}/fl.hdr"]),
        # an OpenEXR cube strip (ImfEnvmap's grid, each face padded from its neighbours), streamed 2026-12-21
        ("convert-strip-exr", ["probe", "convert", hdr, "--to", "strip", "-o", f"{out}/s.exr"]),
        ("diffuse-auto", ["probe", "diffuse", hdr, "-o", f"{out}/e.hdr"]),
        ("diffuse-sh-exr", ["probe", "diffuse", exr, "--method", "sh", "-o", f"{out}/e.exr",
                            "--sh-out", f"{out}/sh.json"]),
        ("diffuse-exact64", ["probe", "diffuse", hdr, "--method", "exact", "--source-height", "64",
                             "-o", f"{out}/e2.hdr"]),
        ("sun", ["probe", "sun", hdr, "--json", f"{out}/sun.json", "-o", f"{out}/nosun.hdr"]),
        ("sun-exr", ["probe", "sun", exr, "--json", f"{out}/sun2.json"]),
    ]


def run(argv: list[str], code: Path | None, limit_gb: float) -> tuple[int, float, int, str]:
    """(exit status, wall s, peak RSS bytes, last line of output) of one CLI process."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(code if code is not None else ROOT)
    env.update(OMP_NUM_THREADS="2", OPENBLAS_NUM_THREADS="2")

    def limit():
        os.nice(10)
        cap = int(limit_gb * (1 << 30))
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))  # never take the shared box's memory

    with tempfile.TemporaryFile("w+") as log:
        t0 = time.perf_counter()
        p = subprocess.Popen([sys.executable, "-m", "relightviewer", *argv, "-q"], stdout=log,
                             stderr=subprocess.STDOUT, env=env, preexec_fn=limit,
                             cwd=tempfile.gettempdir())  # fmt: skip
        # cwd: not the checkout, whose package ``-m`` would import before PYTHONPATH's
        _, status, usage = os.wait4(p.pid, 0)  # this child's own rusage: its peak RSS
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        log.seek(0)
        lines = [ln for ln in log.read().splitlines() if ln.strip()]
    return p.returncode, wall, usage.ru_maxrss * 1024, (lines[-1] if lines else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--height", type=int, default=8192, help="lat-long height (default 8192: 16384x8192)")
    ap.add_argument("--disk", type=int, default=4096, help="angular map side (default 4096)")
    ap.add_argument("--keep", type=Path, help="make/keep the probes in this folder (default: a temp folder, deleted)")
    ap.add_argument("--only", nargs="*", help="case names to run")
    ap.add_argument("--code", type=Path, help="run the package from this folder (PYTHONPATH)")
    ap.add_argument("--limit-gb", type=float, default=12.0, help="address-space cap per process (default 12)")
    args = ap.parse_args()
    folder = args.keep or Path(tempfile.mkdtemp(prefix="rv_bench_memory_"))
    try:
        files = make_probes(folder, args.height, args.disk)
        out = folder / "out"
        out.mkdir(exist_ok=True)
        print(f"inputs: {', '.join(f'{p.name} {p.stat().st_size / 1e6:.0f} MB' for p in files.values())}")
        print("| case | command | exit | peak RSS (MB) | wall (s) |")
        print("|---|---|---|---|---|")
        for name, argv in cases(files, out):
            if args.only and name not in args.only:
                continue
            rc, wall, rss, last = run(argv, args.code, args.limit_gb)
            shown = " ".join(a if not a.startswith(str(folder)) else Path(a).name for a in argv)
            note = "" if rc == 0 else f" ({last[:80]})"
            print(f"| {name} | `{shown}` | {rc}{note} | {rss / 1e6:.0f} | {wall:.1f} |", flush=True)
            for q in out.iterdir():
                q.unlink()
    finally:
        if args.keep is None:
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
