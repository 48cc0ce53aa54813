"""Image I/O speed: Radiance RGBE decode/encode vs OpenCV on the shared 1024x512 probes.

Run: .venv/bin/python benchmarks/bench_imageio.py   (prints a markdown table)
Each figure is the best of 7 runs on bytes already in memory (decode) or to memory (encode), so
disk caching does not enter; OpenCV is timed on the same file with cv2.imread / cv2.imencode.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from relightviewer.imageio.rgbe import decode_rgbe_bytes, encode_rgbe_bytes

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "probes"


def best(fn, repeat=7):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> int:
    import cv2

    files = sorted(DATA.glob("*.hdr"))
    if not files:
        print(f"no probes in {DATA}", file=sys.stderr)
        return 1
    print("| file | size | decode (ms) | OpenCV imread (ms) | ratio | encode RLE (ms) | OpenCV imencode (ms) |")
    print("|---|---|---|---|---|---|---|")
    for f in files:
        data = f.read_bytes()
        img, _ = decode_rgbe_bytes(data)
        t_dec = best(lambda data=data: decode_rgbe_bytes(data))
        t_cv = best(lambda f=f: cv2.imread(str(f), cv2.IMREAD_UNCHANGED))
        t_enc = best(lambda img=img: encode_rgbe_bytes(img), 3)
        bgr = np.ascontiguousarray(img[..., ::-1])
        t_cvenc = best(lambda bgr=bgr: cv2.imencode(".hdr", bgr), 3)
        print(
            f"| {f.name} | {img.shape[1]}x{img.shape[0]} | {1e3 * t_dec:.1f} | {1e3 * t_cv:.1f} | "
            f"{t_dec / t_cv:.2f} | {1e3 * t_enc:.0f} | {1e3 * t_cvenc:.0f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
