"""Atomic writes and input protection for every file the project writes.

A write goes to a temporary file in the destination folder and is renamed over the target only
when complete, so an interrupted or failed write never leaves a half-written file or destroys an
existing one.  :func:`check_outputs` refuses an output path that is also an input of the same
command.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from relightviewer.errors import OutputError

__all__ = ["atomic_write_bytes", "atomic_write_with", "check_outputs"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _prepare(path: Path) -> Path:
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(f"{path}: the folder {folder} does not exist")
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give a file name")
    return folder


def atomic_write_with(path, write_fn: Callable[[str], None]) -> None:
    """Call ``write_fn(temp_path)`` to write a temporary file, then rename it to ``path``.

    The temporary file keeps ``path``'s suffix so that libraries which choose the format by
    extension (OpenEXR, Pillow) do the right thing.
    """
    path = Path(path)
    folder = _prepare(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=folder)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; a normal file respects the umask
    try:
        write_fn(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""

    def _write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(data)

    try:
        atomic_write_with(path, _write)
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from exc


def check_outputs(outputs: Iterable, inputs: Iterable) -> None:
    """Raise :class:`OutputError` if any output path names the same file as an input."""
    resolved = {}
    for p in inputs:
        if p is None:
            continue
        p = Path(p)
        resolved[os.path.realpath(p)] = p
    for out in outputs:
        if out is None:
            continue
        real = os.path.realpath(Path(out))
        if real in resolved:
            raise OutputError(f"{out}: refusing to overwrite an input of this command ({resolved[real]})")
