"""Atomic writes, all-or-nothing output sets and input protection for every file the project writes.

A write goes to a temporary file in the destination folder and is renamed over the target only
when complete, so an interrupted or failed write never leaves a half-written file or destroys an
existing one.  Temporary names start with a dot and hold :data:`TEMP_MARK`
(``.park.rvtmp-k2x9.hdr``), so folder inputs, which skip hidden files, never pick one up.

* A target that exists and is not a regular file (``/dev/null``, a FIFO, a terminal) is written
  *in place*, as every Unix tool does: renaming over it would replace the device with a file.
* Inside :func:`output_transaction` (the command line runs every command in one) the renames are
  deferred to the end: a command writes all of its outputs or none, and two outputs of one
  command on the same file are refused.
* :func:`check_outputs` validates every output of a command before the first is written: its
  folder exists and is writable, it is no folder, it names no input and no other output;
  :func:`check_input_file` makes sure an input is a regular, readable file (a FIFO would block
  the read forever).
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from relightviewer.errors import InputError, OutputError

__all__ = [
    "TEMP_MARK",
    "atomic_write_bytes",
    "atomic_write_with",
    "check_outputs",
    "check_output_path",
    "check_input_file",
    "finite_for_writing",
    "is_temp_name",
    "make_output_folder",
    "output_transaction",
    "OutputTransaction",
]

#: Part of every temporary output name (after a leading dot).
TEMP_MARK = ".rvtmp-"


def is_temp_name(name: str) -> bool:
    """Whether a file name is one of this module's temporary names (or any hidden file)."""
    return Path(name).name.startswith(".")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _is_special(path: Path) -> bool:
    """An existing target that is neither a regular file nor a folder (device, FIFO, socket)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


def _writable(folder: Path) -> bool:
    """Whether this process may create files in ``folder`` (by its effective ids, as a write would)."""
    effective = os.access in os.supports_effective_ids
    return os.access(folder, os.W_OK | os.X_OK, effective_ids=effective)


def _prepare(path: Path) -> Path:
    """Check that ``path`` can be written by rename; returns its folder."""
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(f"{path}: the folder {folder} does not exist")
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give a file name")
    if not _writable(folder):
        raise OutputError(f"{path}: the folder {folder} is not writable")
    return folder


def check_input_file(path, what: str = "") -> Path:
    """``path`` as a :class:`~pathlib.Path` if it is an existing regular file; InputError otherwise.

    A FIFO or a device would block or never end a read, a folder is not a file; the message says
    which (``what`` names the expected file, e.g. ``"an image file"``).
    """
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(mode):
        raise InputError(f"{path}: is a folder, not {what or 'a file'}")
    if not stat.S_ISREG(mode):
        raise InputError(f"{path}: not a regular file (a device, FIFO or socket cannot be read as an input)")
    if not os.access(path, os.R_OK, effective_ids=os.access in os.supports_effective_ids):
        raise InputError(f"{path}: cannot read (permission denied)")
    return path


class OutputTransaction:
    """The outputs of one command: written to temporary files, renamed together by :meth:`commit`.

    Use through :func:`output_transaction`.  ``pending`` holds ``(temp, target, special)``.
    """

    def __init__(self) -> None:
        self.pending: list[tuple[str, Path, bool]] = []
        self.folders: list[Path] = []  # made for the outputs (make_output_folder), removed again on rollback
        self._targets: dict[str, Path] = {}

    def claim(self, path: Path) -> None:
        """Register ``path`` as an output; OutputError when an earlier output has the same file."""
        real = os.path.realpath(path)
        if real in self._targets:
            raise OutputError(f"{path}: given for two outputs of this command (also {self._targets[real]}); "
                              "give each output its own file")
        self._targets[real] = path

    def commit(self) -> None:
        """Move every temporary file onto its target (in place for special files)."""
        try:
            while self.pending:
                tmp, path, special = self.pending[0]
                _finish(tmp, path, special)
                self.pending.pop(0)
        finally:
            self.rollback()

    def rollback(self) -> None:
        """Delete the temporary files not committed."""
        for tmp, _path, _special in self.pending:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        self.pending.clear()
        while self.folders:  # deepest first; a folder that holds anything now stays
            with contextlib.suppress(OSError):
                os.rmdir(self.folders.pop())


_CURRENT: contextvars.ContextVar[OutputTransaction | None] = contextvars.ContextVar("output_transaction",
                                                                                    default=None)


@contextlib.contextmanager
def output_transaction() -> Iterator[OutputTransaction]:
    """Defer every atomic write inside the block until it ends normally; drop them all otherwise.

    The command line runs each command in one, so a command that fails (or is interrupted with
    SIGINT/SIGTERM) after writing some outputs leaves none of them behind.
    """
    tx = OutputTransaction()
    token = _CURRENT.set(tx)
    try:
        yield tx
    except BaseException:
        tx.rollback()
        raise
    finally:
        _CURRENT.reset(token)
    tx.folders.clear()  # the command succeeded: the folders it made are its outputs' home
    tx.commit()


def _finish(tmp: str, path: Path, special: bool) -> None:
    """Put the complete temporary file ``tmp`` at ``path`` (rename, or copy into a special file)."""
    try:
        if special:
            with open(tmp, "rb") as src, open(path, "wb") as dst:
                shutil.copyfileobj(src, dst)
            os.unlink(tmp)
        else:
            os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from exc


def atomic_write_with(path, write_fn: Callable[[str], None]) -> None:
    """Call ``write_fn(temp_path)`` to write a temporary file, then move it to ``path``.

    The temporary file keeps ``path``'s suffix so that libraries which choose the format by
    extension (OpenEXR, Pillow) do the right thing.  Inside :func:`output_transaction` the move
    happens when the transaction ends.  Any ``OSError`` becomes an :class:`OutputError` naming
    ``path``; nothing is left behind on failure.
    """
    path = Path(path)
    tx = _CURRENT.get()
    special = _is_special(path)
    folder = Path(tempfile.gettempdir()) if special else _prepare(path)
    if tx is not None and not special:
        tx.claim(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}{TEMP_MARK}", suffix=path.suffix, dir=folder)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from exc
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; a normal file respects the umask
        write_fn(tmp)
        if tx is not None:
            tx.pending.append((tmp, path, special))
        else:
            _finish(tmp, path, special)
    except BaseException as exc:
        if os.path.exists(tmp) and (tx is None or all(p[0] != tmp for p in tx.pending)):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from exc
        raise


def make_output_folder(folder) -> list[Path]:
    """Create ``folder`` and its missing parents for a command's outputs; returns those created.

    Inside :func:`output_transaction` they are removed again (when empty) if the command fails,
    so a failed command leaves no empty folder behind.  OutputError when one cannot be made.
    """
    folder = Path(folder)
    missing = []
    f = folder
    while not f.is_dir():
        missing.append(f)
        if f.parent == f:
            break
        f = f.parent if str(f.parent) else Path(".")
    tx = _CURRENT.get()
    created: list[Path] = []
    try:
        for f in reversed(missing):
            f.mkdir()
            created.append(f)
            if tx is not None:
                tx.folders.append(f)
    except OSError as exc:
        for f in reversed(created):
            with contextlib.suppress(OSError):
                os.rmdir(f)
        if tx is not None:
            tx.folders = [f for f in tx.folders if f not in created]
        raise OutputError(f"{folder}: cannot create the folder ({exc.strerror or exc})") from exc
    return created


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""

    def _write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(data)

    atomic_write_with(path, _write)


def check_output_path(path, *, made_folder=None) -> Path:
    """``path`` as a :class:`~pathlib.Path` if an output can be written there; OutputError otherwise.

    The checks :func:`atomic_write_with` makes when it writes, made *before* any work: the folder
    exists (or is ``made_folder`` or inside it, a folder the command creates, whose nearest existing
    parent must then be writable), it is writable, and ``path`` is not itself a folder.  A device or
    FIFO passes (it is written in place).
    """
    path = Path(path)
    if _is_special(path):
        return path
    try:
        is_dir = path.is_dir()
    except OSError as exc:  # a name too long, a loop of links ...
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    if is_dir:
        raise OutputError(f"{path}: is a folder; give a file name")
    folder = path.parent if str(path.parent) else Path(".")
    if made_folder is not None and not folder.is_dir():
        made = Path(made_folder)
        if folder == made or made in folder.parents:
            folder, new = made, []
            while not folder.is_dir():
                if folder.exists() or folder.parent == folder:
                    raise OutputError(f"{made}: cannot create the folder ({folder} is not a folder)")
                new.append(folder.name)
                folder = folder.parent if str(folder.parent) else Path(".")
            _check_names(made, folder, new)
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise OutputError(f"{path}: the folder {folder} {what}")
    if not _writable(folder):
        raise OutputError(f"{path}: the folder {folder} is not writable")
    try:
        longest = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255
    if len(os.fsencode(path.name)) + 16 > longest:  # the temporary name adds a dot, a mark and 8 characters
        raise OutputError(f"{path.name[:40]}...: the file name is too long ({len(path.name)} characters; "
                          f"at most {longest - 16} here)")
    return path


def _check_names(made: Path, existing: Path, names: list[str]) -> None:
    """The folders to create below ``existing`` must have names the file system takes."""
    try:
        longest = os.pathconf(existing, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255
    for name in names:
        if len(os.fsencode(name)) > longest:
            raise OutputError(f"{str(made)[:60]}...: cannot create the folder (a name of {len(name)} characters; at "
                              f"most {longest} here)")


def check_outputs(outputs: Iterable, inputs: Iterable, *, made_folder=None) -> None:
    """Validate every output of a command before the first is written (so a bad last output costs
    no work): each must be writable (:func:`check_output_path`; ``made_folder`` is a folder the
    command creates), none may name an input, and no two the same file.  Raises OutputError."""
    resolved = {}
    for p in inputs:
        if p is None:
            continue
        p = Path(p)
        resolved[os.path.realpath(p)] = p
    seen: dict[str, Path] = {}
    for out in outputs:
        if out is None:
            continue
        real = os.path.realpath(Path(out))
        if real in resolved:
            raise OutputError(f"{out}: refusing to overwrite an input of this command ({resolved[real]})")
        if real in seen and not _is_special(Path(out)):
            raise OutputError(f"{out}: given for two outputs of this command (also {seen[real]}); "
                              "give each output its own file")
        seen[real] = Path(out)
    for out in outputs:
        if out is not None:
            check_output_path(out, made_folder=made_folder)


def finite_for_writing(path, image):
    """``image`` (float data) as float32 ready to store; InputError naming ``path`` when it holds NaN
    or infinite values, or values beyond float32 that would be stored as infinite.

    Nothing is written then: a file of Inf or NaN pixels poisons everything that reads it.
    """
    import numpy as np

    image = np.asarray(image)
    if image.dtype.kind != "f":
        return image
    with np.errstate(over="ignore"):
        as32 = image.astype(np.float32, copy=False)
    finite = np.isfinite(as32)
    if not finite.all():
        bad = int(as32.size - np.count_nonzero(finite))
        raise InputError(f"{path}: cannot write NaN or infinite values ({bad} of them: an input too bright or an "
                         "exposure too short?); nothing was written")
    return as32
