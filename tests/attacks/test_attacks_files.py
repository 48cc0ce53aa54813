"""Attack corpus, part 2 (issue 14): broken, hostile and special input files.

In-process attacks (:func:`attack_inprocess`, a SIGALRM turns a hang into a failure) for files that
are corrupt, truncated, mislabelled, of the wrong shape, unreadable, FIFOs or devices, or whose
pixels make an output of Inf; one memory-limited child (:func:`attack_batch`, ``RLIMIT_AS`` 1 GB)
for the files that declare far more pixels than they hold.  Every attack ends with exit status 2,
one error line naming the file or option, no traceback, nothing written and no input changed.
"""

from __future__ import annotations

import os
import struct
import zlib

import numpy as np
import pytest
from attack_harness import MEMORY_LIMIT, Arena, attack_batch, attack_inprocess, unprivileged
from attack_harness import expand_argv as _argv

P = "{probe.hdr}"
BRACKET = ["{exp_0.png}", "{exp_1.png}", "{exp_2.png}", "--times", "{times.txt}"]


def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return len(body).to_bytes(4, "big") + kind + body + zlib.crc32(kind + body).to_bytes(4, "big")


def png_declaring(width: int, height: int) -> bytes:
    """A valid-looking PNG header declaring ``width`` x ``height`` RGB pixels, with almost no data."""
    ihdr = width.to_bytes(4, "big") + height.to_bytes(4, "big") + bytes([8, 2, 0, 0, 0])
    return (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", zlib.compress(b"\0" * 64))
            + _png_chunk(b"IEND", b""))


def rgbe_declaring(height: int, width: int, body: bytes = b"\x02\x02\x00\x10" + b"\x80\x01" * 32) -> bytes:
    return b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n" + f"-Y {height} +X {width}\n".encode() + body


def exr_declaring(valid: bytes, width: int, height: int) -> bytes:
    """``valid`` (a small EXR) with its data and display windows patched to ``width`` x ``height``."""
    out = bytearray(valid)
    for name in (b"dataWindow\x00box2i\x00", b"displayWindow\x00box2i\x00"):
        at = out.index(name) + len(name) + 4  # after the attribute's size field
        out[at : at + 16] = struct.pack("<4i", 0, 0, width - 1, height - 1)
    return bytes(out)


def _nan_exr(path) -> None:
    import OpenEXR

    img = np.ones((4, 8, 3), np.float32)
    img[1, 2, 0] = np.nan
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                 {"RGB": img}).write(str(path))


@pytest.fixture(scope="module")
def arena(tmp_path_factory):
    """One arena for the module: every attack must leave it exactly as it found it."""
    a = Arena(tmp_path_factory.mktemp("files"))
    photo = (a / "photo.png").read_bytes()
    exr = (a / "probe.exr").read_bytes()
    a.add("truncated.png", photo[: len(photo) // 2])
    a.add("text.png", "not a picture at all\n")
    a.add("empty.hdr", b"")
    a.add("truncated.exr", exr[: len(exr) // 2])
    a.add("garbage.exr", b"\x76\x2f\x31\x01" + b"\xff" * 60)
    a.add("bomb.png", png_declaring(100000, 100000))
    a.add("negative.hdr", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y -5 +X 10\n" + b"\0" * 200)
    a.add("orient.hdr", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n+Q 5 +Z 10\n" + b"\0" * 200)
    a.add("exposure.hdr", (a / "probe.hdr").read_bytes().replace(b"\n\n", b"\nEXPOSURE=1e300\nEXPOSURE=1e300\n\n", 1))
    a.add("short_rle.hdr", rgbe_declaring(16, 32, b"\x02\x02\x00\x20\x85"))
    a.add_image("wide.hdr", np.ones((8, 24, 3), np.float32))  # 3:1, not a lat-long
    a.add_image("bright.exr", np.full((8, 16, 3), 3e38, np.float32))  # diffuse irradiance overflows float32
    a.add_image("small.png", np.zeros((5, 7, 3), np.uint8))
    _nan_exr(a / "nan.exr")
    a.add("sh.json", "{not json")
    a.add("sh_fields.json", '{"format": "relightviewer-sh", "radiance": [[1, 2]]}')
    a.add("bad_times.txt", "exp_0.png fast\nexp_1.png 1/25\nexp_2.png 1/6\n")
    a.add("times2.txt", "bomb.png 1/100\nexp_1.png 1/25\nfifo.hdr 1/100\n")
    a.add("curve.csv", "z,g_r,g_g,g_b\n0,a,b,c\n")
    for face in ("px", "nx", "py", "ny", "pz"):
        a.add_image(f"sky_{face}.hdr", np.ones((4, 4, 3), np.float32))
    a.add_image("sky_nz.hdr", np.ones((5, 5, 3), np.float32))
    (a / "folder").mkdir()
    os.mkfifo(a / "fifo.hdr")
    os.symlink("loop.hdr", a / "loop.hdr")
    a.snapshot()
    return a


CASES = [
    # corrupt, truncated and mislabelled files (item 13: the message says what is wrong)
    ("png-truncated", ["probe", "convert", "{truncated.png}", "--to", "latlong", "-o", "{d}/o.hdr"],
     "truncated.png: corrupt or truncated"),
    ("png-is-text", ["reflectance", "{text.png}", "{photo.png}", "-o", "{d}/r.exr"], "text.png: not an image"),
    ("empty-file", ["probe", "diffuse", "{empty.hdr}", "-o", "{d}/d.hdr"], "empty.hdr: empty file"),
    ("exr-truncated", ["probe", "sun", "{truncated.exr}", "--json", "{d}/s.json"], "truncated.exr"),
    ("exr-garbage-header", ["probe", "convert", "{garbage.exr}", "--to", "angular", "-o", "{d}/o.hdr"],
     "garbage.exr: not a readable OpenEXR"),
    ("png-bomb-100000", ["probe", "convert", "{bomb.png}", "--to", "latlong", "-o", "{d}/o.hdr"], "bomb.png"),
    ("merge-png-bomb", ["hdr", "merge", "{bomb.png}", "{exp_1.png}", "--times", "{times2.txt}", "-o", "{d}/r.hdr"],
     "bomb.png"),
    ("rgbe-negative-size", ["probe", "convert", "{negative.hdr}", "--to", "latlong", "-o", "{d}/o.exr"],
     "negative.hdr"),
    ("rgbe-bad-orientation", ["probe", "diffuse", "{orient.hdr}", "-o", "{d}/d.hdr"], "orient.hdr"),
    ("rgbe-exposure-1e600", ["probe", "convert", "{exposure.hdr}", "--to", "latlong", "-o", "{d}/o.hdr"],
     "exposure.hdr: the EXPOSURE values"),
    ("rgbe-short-rle", ["probe", "convert", "{short_rle.hdr}", "--to", "latlong", "-o", "{d}/o.hdr"],
     "short_rle.hdr"),
    ("exr-nan-pixels", ["probe", "diffuse", "{nan.exr}", "-o", "{d}/d.hdr"], "nan.exr: .*NaN"),
    # shapes and layouts
    ("latlong-3-to-1", ["probe", "convert", "{wide.hdr}", "--from", "latlong", "--to", "cross-v", "-o",
                        "{d}/o.hdr"], "wide.hdr"),
    ("angular-not-square", ["probe", "convert", "{wide.hdr}", "--from", "angular", "--to", "latlong", "-o",
                            "{d}/o.hdr"], "wide.hdr"),
    ("faces-of-two-sizes", ["probe", "convert", "{d}/sky_{face}.hdr", "--to", "latlong", "-o", "{d}/o.hdr"],
     "sky_nz.hdr: cube faces"),
    ("mirrorball-not-square", ["probe", "mirrorball", "{photo.png}", "-o", "{d}/m.hdr"], "photo.png: .*square"),
    ("reflectance-one-photo", ["reflectance", "{photo.png}", "-o", "{d}/r.exr"], "at least 2 photos"),
    ("reflectance-two-sizes", ["reflectance", "{photo.png}", "{small.png}", "-o", "{d}/r.exr"], "small.png"),
    ("merge-mask-size", ["hdr", "merge", *BRACKET, "--mask", "{small.png}", "-o", "{d}/r.hdr"], "small.png: mask"),
    # side files
    ("blend-sh-from-not-json", ["probe", "blend", P, P, "-w", "0.5", "--sh-from", "{sh.json}", "{sh.json}",
                                "--sh-out", "{d}/b.json"], "sh.json"),
    ("blend-sh-from-bad-fields", ["probe", "blend", P, P, "-w", "0.5", "--sh-from", "{sh_fields.json}",
                                  "{sh_fields.json}", "--sh-out", "{d}/b.json"], "sh_fields.json"),
    ("merge-times-garbage", ["hdr", "merge", "{exp_0.png}", "{exp_1.png}", "{exp_2.png}", "--times",
                             "{bad_times.txt}", "-o", "{d}/r.hdr"], "bad_times.txt"),
    ("merge-response-garbage", ["hdr", "merge", *BRACKET, "--response", "{curve.csv}", "-o", "{d}/r.hdr"],
     "curve.csv"),
    # special inputs (item 8: a FIFO blocks forever unless refused before it is opened)
    ("fifo-probe", ["probe", "convert", "{fifo.hdr}", "--to", "latlong", "-o", "{d}/o.hdr"], "fifo.hdr: not a regular"),
    ("fifo-photo", ["reflectance", "{fifo.hdr}", "{photo.png}", "-o", "{d}/r.exr"], "fifo.hdr"),
    ("fifo-bracket", ["hdr", "merge", "{fifo.hdr}", "{exp_1.png}", "--times", "{times2.txt}", "-o", "{d}/r.hdr"],
     "fifo.hdr"),
    ("dev-zero-input", ["probe", "diffuse", "/dev/zero", "-o", "{d}/d.hdr"], "/dev/zero: not a regular"),
    ("symlink-loop", ["probe", "convert", "{loop.hdr}", "--to", "latlong", "-o", "{d}/o.hdr"], "loop.hdr"),
    ("folder-as-probe", ["probe", "diffuse", "{folder}", "-o", "{d}/d.hdr"], "folder"),
    ("missing-input", ["probe", "sun", "{d}/nope.hdr", "--json", "{d}/s.json"], "nope.hdr: no such file"),
    # outputs
    ("output-name-too-long", ["probe", "convert", P, "--to", "latlong", "-o", "{d}/" + "n" * 300 + ".hdr"],
     "too long"),
    ("output-folder-is-a-file", ["probe", "convert", P, "--to", "latlong", "-o", "{probe.exr}/o.hdr"],
     "is not a folder"),
    # item 4: pixels that would make an output of Inf are refused, nothing written
    ("diffuse-overflows", ["probe", "diffuse", "{bright.exr}", "--method", "sh", "-o", "{d}/d.exr"],
     "NaN or infinite"),
]

#: Problems only the input's pixels show (progress lines may come before the error).
LATE = {"diffuse-overflows", "merge-mask-size", "reflectance-two-sizes", "merge-response-garbage", "png-is-text",
        "merge-png-bomb"}


@pytest.mark.parametrize("name, argv, match", CASES, ids=[c[0] for c in CASES])
def test_bad_file_is_refused_cleanly(arena, capsys, name, argv, match):
    outcome = attack_inprocess(_argv(arena, argv), capsys)
    arena.assert_clean(outcome, match, late=name in LATE)


def test_unreadable_input_is_reported_as_unreadable(capsys):
    """Item 13: a PNG that cannot be read (permissions) is not "corrupt or truncated"."""
    with Arena.world() as arena:
        os.chmod(arena / "photo.png", 0)
        os.chmod(arena.root, 0o777)  # the output's folder is writable: the read is what fails
        arena.snapshot()
        with unprivileged():
            outcome = attack_inprocess(["reflectance", arena / "photo.png", arena / "exp_0.png", "-o",
                                        arena.root / "r.exr"], capsys)
        arena.assert_clean(outcome, "photo.png: cannot read \\(permission denied\\)")


def test_memory_limit_env_garbage_is_one_line(arena, capsys, monkeypatch):
    monkeypatch.setenv("RELIGHTVIEWER_MEMORY_LIMIT", "lots")
    outcome = attack_inprocess(["probe", "convert", arena / "probe.hdr", "--to", "latlong", "-o",
                                arena.root / "o.hdr"], capsys)
    arena.assert_clean(outcome, "RELIGHTVIEWER_MEMORY_LIMIT")


def test_special_output_is_written_in_place(arena, capsys):
    """Item 1: /dev/null as an output is written into, not replaced by a regular file."""
    outcome = attack_inprocess(["probe", "diffuse", arena / "probe.hdr", "--sh-out", "/dev/null", "-q"], capsys)
    assert outcome.rc == 0 and "Traceback" not in outcome.err, outcome.err
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")
    assert not arena.changes()


def test_declared_sizes_stay_under_one_gigabyte(tmp_path):
    """Item 2: files of a few bytes that declare 16384x8192, 32767x6000, 12000² and 100000² pixels,
    and --size 100000, are refused in one child limited to 1 GB of address space."""
    arena = Arena(tmp_path)
    arena.add("big.png", png_declaring(16384, 8192))
    arena.add("bomb.png", png_declaring(100000, 100000))
    arena.add("rle.hdr", rgbe_declaring(6000, 32767))
    exr = (arena / "probe.exr").read_bytes()
    arena.add("big.exr", exr_declaring(exr, 12000, 12000))
    arena.add("mid.exr", exr_declaring(exr, 8000, 8000))  # within the budget: a bomb by its file size
    d = arena.root
    runs = {
        "big.png": ["probe", "convert", d / "big.png", "--to", "latlong", "-o", d / "o.hdr"],
        "bomb.png": ["probe", "diffuse", d / "bomb.png", "-o", d / "o.hdr"],
        "rle.hdr": ["probe", "convert", d / "rle.hdr", "--to", "latlong", "-o", d / "o.hdr"],
        "big.exr": ["probe", "sun", d / "big.exr", "--json", d / "s.json"],
        "mid.exr": ["probe", "convert", d / "mid.exr", "--to", "latlong", "-o", d / "o.hdr"],
        "--size": ["probe", "convert", d / "probe.hdr", "--to", "faces", "--size", "100000", "-o", d / "f.hdr"],
    }
    outcomes = attack_batch(list(runs.values()))
    for (what, _run), outcome in zip(runs.items(), outcomes):
        arena.assert_clean(outcome, what.replace(".", "\\."))
        assert outcome.peak < MEMORY_LIMIT, (what, outcome.peak)
