"""OpenEXR envmap conventions: OpenEXR's own cube / lat-long pairs converted into each other.

For each pair in shared/data/cubemaps (KernerEnv, Orientation) the cube is converted to a
lat-long of the file's size and compared with OpenEXR's lat-long of the same scene (and the
lat-long to a cube, compared with the cube file), as the mean relative difference
``mean |a − b| / mean |b|`` after a k × k box reduction of both (k = 4: the issue's figure;
k = 2 also shown).  Rows:

- ``before``: the arrays as stored, through ``convert_probe`` with the ``strip`` layout's texel
  centres (the project before ImfEnvmap's conventions were read);
- ``nearest (ImfEnvmap)``: every OpenEXR lat-long pixel takes the nearest cube pixel by ImfEnvmap's
  own ``LatLongMap::direction`` → ``CubeMap::faceAndPixelPosition`` / ``pixelPosition`` (the floor
  the issue names; lat-long → cube: the nearest lat-long pixel of each cube pixel);
- ``ours grid``: both files through ``read_probe`` (resampled from ImfEnvmap's grid onto ours),
  converted, compared on our grid;
- ``file, via our grid``: read (resampled onto our grid), converted, written (resampled onto
  ImfEnvmap's grid), compared with the other file as stored: the detour any other output takes;
- ``file``: what ``probe convert IN --to latlong|cube -o OUT.exr`` writes (an envmap into an
  envmap: converted straight on ImfEnvmap's grids, ``imf_envmap.convert_envmap``), compared with
  the other file as stored.

Usage: ``.venv/bin/python benchmarks/bench_envmap.py [--data DIR]``
"""

from __future__ import annotations

import argparse
import functools
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from relightviewer.imageio import read_image
from relightviewer.probe import imf_envmap as imf
from relightviewer.probe.convert import convert_probe
from relightviewer.probe.io import read_probe
from relightviewer.tasks.convert import ConvertOptions, run_convert

PAIRS = (("KernerEnv", "KernerEnvCube.exr", "KernerEnvLatLong.exr"),
         ("Orientation", "OrientationCube.exr", "OrientationLatLong.exr"))  # fmt: skip


METHODS = ("before", "nearest (ImfEnvmap)", "ours grid", "file, via our grid", "file")


def reduce(a: np.ndarray, k: int) -> np.ndarray:
    h, w = a.shape[0] // k * k, a.shape[1] // k * k
    return a[:h, :w].reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3), dtype=np.float64)


def rel(a, b, k: int) -> float:
    ra, rb = reduce(a, k), reduce(b, k)
    return float(np.abs(ra - rb).mean() / np.abs(rb).mean())


def nearest_latlong(cube: np.ndarray, h: int, w: int) -> np.ndarray:
    x, y = imf.direction_to_strip(imf.latlong_directions(h, w), cube.shape[1])
    return cube[np.rint(y).astype(int), np.rint(x).astype(int)]


def nearest_cube(ll: np.ndarray, n: int) -> np.ndarray:
    x, y = imf.direction_to_latlong(imf.strip_directions(n), *ll.shape[:2])
    return ll[np.clip(np.rint(y).astype(int), 0, ll.shape[0] - 1), np.rint(x).astype(int) % ll.shape[1]]


def _cli(path: Path, to: str, size: int) -> np.ndarray:
    """What ``probe convert PATH --to TO --size SIZE -o OUT.exr`` writes."""
    with tempfile.TemporaryDirectory() as tmp:
        run_convert(ConvertOptions(path, to=to, size=size, output=Path(tmp) / "out.exr"))
        return read_image(Path(tmp) / "out.exr")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = Path(__file__).resolve().parents[1]
    parser.add_argument("--data", type=Path, default=Path(os.environ.get("RELIGHTVIEWER_SHARED_DATA",
                                                                            here.parent / "shared" / "data")))
    args = parser.parse_args(argv)
    folder = args.data / "cubemaps"
    print("| pair | direction | method | k=4 (issue) | k=2 | time s |")
    print("|---|---|---|---|---|---|")
    for name, cube_file, ll_file in PAIRS:
        cube_raw, ll_raw = read_image(folder / cube_file), read_image(folder / ll_file)
        h, w, n = ll_raw.shape[0], ll_raw.shape[1], cube_raw.shape[1]
        cube_ours, _ = read_probe(folder / cube_file)
        ll_ours, _ = read_probe(folder / ll_file)
        cases = (
            ("cube → lat-long", "strip", "latlong", h, cube_raw, cube_ours, ll_raw, ll_ours, folder / cube_file,
             functools.partial(nearest_latlong, cube_raw, h, w), imf.latlong_to_imf),
            ("lat-long → cube", "latlong", "strip", n, ll_raw, ll_ours, cube_raw, cube_ours, folder / ll_file,
             functools.partial(nearest_cube, ll_raw, n), imf.strip_to_imf),
        )  # fmt: skip
        for direction, src, dst, size, src_raw, src_ours, ref_raw, ref_ours, path, nearest, to_imf in cases:
            for method in METHODS:
                t = time.perf_counter()
                if method == "before":
                    out = convert_probe(src_raw, src, dst, size=size)
                elif method == "nearest (ImfEnvmap)":
                    out = nearest()
                elif method == "file":
                    out = _cli(path, dst, size)
                else:
                    out = convert_probe(src_ours, src, dst, size=size)
                    out = to_imf(out) if method == "file, via our grid" else out
                secs = time.perf_counter() - t
                ref = ref_ours if method == "ours grid" else ref_raw
                print(f"| {name} | {direction} | {method} | {rel(out, ref, 4):.4f} | {rel(out, ref, 2):.4f} | "
                      f"{secs:.2f} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
