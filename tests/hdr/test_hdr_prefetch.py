"""``hdr merge``'s start-up: the exposures decoded in background threads while the command imports
numpy (:func:`relightviewer.imageio.ldr.prefetch_ldr`), and the command line building only the
argument tree of the command it runs.  Nothing here may change a number, a message or a file."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import textwrap
import threading
import warnings
import zlib

import numpy as np
import pytest
from hdr_helpers import scene
from PIL import Image

from relightviewer import cli
from relightviewer.hdr import as_stack, merge_exposures
from relightviewer.hdr.synthetic import bracket_times, make_stack, write_stack
from relightviewer.imageio import ldr, write_image
from relightviewer.imageio.ldr import prefetch_ldr, read_ldr


@pytest.fixture(scope="module")
def bracket(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bracket")
    rad = scene(32, 64)
    paths = write_stack(folder, make_stack(rad, bracket_times(rad, 5, 1.0), "s-curve", seed=2))
    return folder, paths


def _prefetch_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "ldr-prefetch"]


def _fields(im):
    return (im.codes.dtype, im.codes.shape, im.codes.tobytes(), im.bit_depth, im.exposure_time, im.f_number, im.iso)


def _images(folder):
    """One file of every kind read_ldr decodes: 8-bit RGB / grey / palette PNG, JPEG with EXIF, TIFF,
    16-bit grey and 16-bit colour PNG (OpenCV's, so not prefetched)."""
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (32, 48, 3), dtype=np.uint8)
    paths = {}
    for name, im in (("rgb.png", Image.fromarray(rgb)), ("grey.png", Image.fromarray(rgb[..., 0])),
                     ("pal.png", Image.fromarray(rgb).quantize(16)), ("tif.tif", Image.fromarray(rgb))):
        im.save(folder / name)
        paths[name] = folder / name
    exif = Image.Exif()
    exif[0x8769] = {33434: 1 / 250, 33437: 8.0, 34855: 200}
    Image.fromarray(rgb).save(folder / "exif.jpg", exif=exif.tobytes())
    paths["exif.jpg"] = folder / "exif.jpg"
    write_image(folder / "g16.png", rng.integers(0, 65536, (32, 48), dtype=np.uint16), bit_depth=16)
    write_image(folder / "c16.png", rng.integers(0, 65536, (32, 48, 3), dtype=np.uint16), bit_depth=16)
    paths["g16.png"], paths["c16.png"] = folder / "g16.png", folder / "c16.png"
    return paths


def test_prefetched_images_read_as_without(tmp_path):
    paths = _images(tmp_path)
    plain = {k: _fields(read_ldr(p)) for k, p in paths.items()}
    with prefetch_ldr(paths.values(), workers=2) as pf:
        assert len(pf._items) == len(paths) - 1  # the 16-bit colour PNG is left to OpenCV
        got = {k: _fields(read_ldr(p)) for k, p in paths.items()}
        assert not pf._items  # every prefetched image was taken
    assert got == plain
    assert plain["exif.jpg"][4] == pytest.approx(1 / 250) and plain["c16.png"][3] == 16
    assert not _prefetch_threads() and not ldr._PREFETCHES


def test_reader_decodes_what_no_thread_reached(tmp_path, monkeypatch):
    """With room for one decoded image ahead, the workers wait and read_ldr decodes the rest."""
    paths = list(_images(tmp_path).values())
    monkeypatch.setattr(ldr, "PREFETCH_BYTES", 1)
    plain = [_fields(read_ldr(p)) for p in paths]
    with prefetch_ldr(paths, workers=1):
        got = [_fields(read_ldr(p)) for p in paths]
    assert got == plain


def _error(path) -> str:
    try:
        read_ldr(path)
    except Exception as exc:  # noqa: BLE001 - the message and type are what is compared
        return f"{type(exc).__name__}: {exc}"
    return "no error"


def _png_header(w: int, h: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))


def test_bad_files_keep_read_ldrs_errors(tmp_path):
    good = tmp_path / "good.png"
    Image.fromarray(np.random.default_rng(1).integers(0, 256, (64, 64, 3), dtype=np.uint8)).save(good)
    truncated = tmp_path / "truncated.png"
    truncated.write_bytes(good.read_bytes()[:4000])
    text = tmp_path / "text.png"
    text.write_text("not a picture")
    raw = tmp_path / "shot.nef"
    raw.write_bytes(good.read_bytes())
    fifo = tmp_path / "pipe.png"
    os.mkfifo(fifo)
    huge = tmp_path / "huge.png"  # declares 12000 x 12000 pixels (Pillow warns of a bomb): over the budget
    huge.write_bytes(_png_header(12000, 12000) + good.read_bytes()[33:])
    bad = [truncated, text, raw, fifo, tmp_path / "missing.png", tmp_path, huge]
    plain = [_error(p) for p in bad]
    assert all(e != "no error" for e in plain), plain
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with prefetch_ldr([*bad, good], workers=2) as pf:  # nothing raised, the FIFO not opened
            assert list(pf._items) == [ldr._prefetch_key(truncated), ldr._prefetch_key(good)]
            assert [_error(p) for p in bad] == plain
            assert _error(good) == "no error"
    assert not caught, [str(w.message) for w in caught]


def _merge_cmd(folder, paths, out) -> list[str]:
    return ["hdr", "merge", *map(str, paths), "--times", str(folder / "image_list.txt"), "-q", "-o", str(out)]


def test_merge_command_writes_the_librarys_bytes(bracket, tmp_path, capsys):
    """The CLI (prefetching) writes exactly what the library writes from files read one by one."""
    folder, paths = bracket
    assert cli.main(_merge_cmd(folder, paths, tmp_path / "cli.hdr")) == 0
    assert not _prefetch_threads() and not ldr._PREFETCHES
    times = [float(line.split()[1]) for line in (folder / "image_list.txt").read_text().splitlines()[1:]]
    result = merge_exposures(as_stack([read_ldr(p) for p in paths], times, names=[str(p) for p in paths]))
    write_image(tmp_path / "lib.hdr", result.radiance)
    assert (tmp_path / "cli.hdr").read_bytes() == (tmp_path / "lib.hdr").read_bytes()
    assert capsys.readouterr().out.startswith(f"{tmp_path / 'cli.hdr'}: 64x32 radiance, range ")


def test_merge_error_stops_the_prefetch(bracket, tmp_path, capsys):
    folder, paths = bracket
    cmd = _merge_cmd(folder, paths, tmp_path / "x.hdr")
    cmd[cmd.index("--times") + 1] = str(tmp_path / "nolist.txt")
    assert cli.main(cmd) == 2
    err = capsys.readouterr().err
    assert err == f"relightviewer hdr: error: {tmp_path / 'nolist.txt'}: no such exposure list file\n"
    assert not _prefetch_threads() and not ldr._PREFETCHES
    assert not (tmp_path / "x.hdr").exists()


def _in_child(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_help_texts_unchanged_and_only_the_command_run_is_built():
    """``relightviewer --help`` imports no numpy; ``hdr merge --help`` imports no other command's
    module; both print what the parser of every command prints."""
    code = """
        import contextlib, io, sys
        from relightviewer import cli
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), contextlib.suppress(SystemExit):
            cli.main(ARGV)
        numpy = "numpy" in sys.modules
        others = [m for m in sys.modules if m.startswith("relightviewer.commands.") and not m.endswith(".hdr")]
        full = cli.build_parser()
        sub = next(a for a in full._actions if a.dest == "command").choices["hdr"]
        merge = next(a for a in sub._actions if a.dest == "hdr_verb").choices["merge"]
        print(buf.getvalue() == (full if ARGV == ["--help"] else merge).format_help(), numpy, len(others))
    """
    assert _in_child(code.replace("ARGV", '["--help"]')).split() == ["True", "False", "6"]
    assert _in_child(code.replace("ARGV", '["hdr", "merge", "--help"]')).split() == ["True", "False", "0"]


def test_no_idle_core_no_prefetch(bracket, monkeypatch):
    """On a busy machine nothing is opened or decoded ahead (a thread would only slow the reader)."""
    folder, paths = bracket
    monkeypatch.setattr(ldr, "_idle_cores", lambda: 0)
    with prefetch_ldr(paths) as pf:
        assert not pf._items and not _prefetch_threads()
        assert read_ldr(paths[0]).codes.shape == (32, 64, 3)
    monkeypatch.setattr(ldr, "_idle_cores", lambda: 1)
    with prefetch_ldr(paths) as pf:
        assert len(pf._items) == len(paths) and len(pf._threads) == 1


def test_idle_cores_from_the_run_queue(monkeypatch, tmp_path):
    cores = len(os.sched_getaffinity(0))
    real_open = open

    def fake(text):
        monkeypatch.setattr("builtins.open", lambda p, *a, **k: real_open(tmp_path / "la") if p == "/proc/loadavg"
                            else real_open(p, *a, **k))
        (tmp_path / "la").write_text(text)

    fake("0.5 0.4 0.3 1/120 999\n")
    assert ldr._idle_cores() == cores - 1
    fake(f"9.0 8.0 7.0 {cores + 3}/120 999\n")
    assert ldr._idle_cores() == 0


def test_collector_paused_for_the_merge_and_restored(bracket, tmp_path, monkeypatch):
    import gc

    import relightviewer.tasks.merge as task

    folder, paths = bracket
    seen, real = [], task.run_merge
    monkeypatch.setattr(task, "run_merge", lambda *a, **k: seen.append(gc.isenabled()) or real(*a, **k))
    frozen = gc.get_freeze_count()
    assert gc.isenabled()
    assert cli.main(_merge_cmd(folder, paths, tmp_path / "gc.hdr")) == 0
    assert seen == [False] and gc.isenabled()
    assert gc.get_freeze_count() == frozen  # only the program itself (argv None) freezes on its way out


def test_program_freezes_the_collector_on_exit():
    out = _in_child("""
        import atexit, gc, sys
        atexit.register(lambda: print("frozen", gc.get_freeze_count() > 0))
        sys.argv = ["relightviewer", "--version"]
        from relightviewer.cli import main
        sys.exit(main())
    """)
    assert out.split("\n")[-2] == "frozen True", out


def test_imageio_loads_numpy_only_when_used(bracket):
    """The prefetch starts before numpy loads; every name the package exports still resolves."""
    folder, paths = bracket
    out = _in_child(f"""
        import sys
        from relightviewer.imageio.ldr import prefetch_ldr
        with prefetch_ldr({[str(p) for p in paths]!r}, workers=1):
            before = "numpy" in sys.modules
            import relightviewer.imageio as io
            names = [n for n in io.__all__ if getattr(io, n, None) is None]
            from relightviewer.imageio import read_ldr
            codes = read_ldr({str(paths[0])!r}).codes.shape
        print(before, names, codes)
    """)
    assert out.strip() == "False [] (32, 64, 3)", out
