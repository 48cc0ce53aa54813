"""Remembered results of the lighting session's pure probe computations, keyed by content.

Preparing a probe (resampling it to a cube, splitting its sun off, the exact irradiance cube that
decides between SH and a cube) costs 0.1-1 s for a 1k probe and depends on nothing but the pixel
values and a few options.  The same probe is prepared again whenever a session meets it again: the
viewer re-opening a file or switching back to a scene probe, ``render`` called repeatedly from a
script, every renderer built on the default scene.  :class:`ContentMemo` keeps the last results
under a digest of the input arrays' bytes (BLAKE2b, ~1 GB/s) and the options, within a byte budget,
least recently used first out.  Inputs larger than :data:`MAX_INPUT_BYTES` are not hashed (a 16k
probe would cost a second to hash and its results would not fit), results larger than a quarter of
the budget are not kept.

Results are stored and returned read-only, so a caller cannot change what another one gets; the
lock makes it safe for the GUI's worker threads (two threads missing the same key both compute it,
the later result replaces the first; both are the same values).

With ``disk=True`` a result is also kept between runs, in ``lighting/`` beside the occlusion cache
(:func:`relightviewer.lighting.occlusion.cache_dir`; ``RELIGHTVIEWER_CACHE_DIR=off`` turns both off),
as ``.npz`` files without pickles, at most :data:`DISK_BUDGET` bytes (oldest used first out): the
viewer's default sky is then lit at once from the second launch on.  Disk keys include a fingerprint
of the package's source files (size and mtime of every ``.py``), so an edited or upgraded
relightviewer never reads results of other code.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import threading
from collections import OrderedDict
from collections.abc import Callable

import numpy as np

__all__ = ["ContentMemo", "LIGHTING_MEMO", "MAX_INPUT_BYTES", "DISK_BUDGET", "write_npz_atomically"]

#: Array inputs above this size are computed without looking up or keeping anything.
MAX_INPUT_BYTES = 64 << 20
#: Most bytes the on-disk lighting cache keeps (least recently used files removed first).
DISK_BUDGET = 256 << 20
_DISK_FORMAT = 1


def _frozen(value):
    """``value`` with every array in it made read-only (tuples and lists walked), and its bytes."""
    if isinstance(value, np.ndarray):
        if value.flags.writeable:
            value = value.view()
            value.flags.writeable = False
        return value, value.nbytes
    if isinstance(value, (tuple, list)):
        parts = [_frozen(v) for v in value]
        return type(value)(p[0] for p in parts), sum(p[1] for p in parts)
    return value, 0


_FINGERPRINT: list[str] = []


def code_fingerprint() -> str:
    """Digest of every ``.py`` file of the package (relative path, size, mtime): part of disk keys."""
    if not _FINGERPRINT:
        from pathlib import Path

        root = Path(__file__).resolve().parents[1]
        h = hashlib.blake2b(digest_size=12)
        for path in sorted(root.rglob("*.py")):
            st = path.stat()
            h.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns};".encode())
        _FINGERPRINT.append(h.hexdigest())
    return _FINGERPRINT[0]


def disk_dir():
    """The on-disk lighting cache folder, or ``None`` when caching is off."""
    from relightviewer.lighting.occlusion import cache_dir

    folder = cache_dir()
    return None if folder is None else folder.parent / "lighting"


def _encode(value, arrays: dict) -> object:
    """A JSON tree of ``value`` whose arrays are stored in ``arrays`` (``a0``, ``a1``, ...)."""
    from dataclasses import fields, is_dataclass

    from relightviewer.diffuse.sun import SunInfo

    if isinstance(value, np.ndarray):
        name = f"a{len(arrays)}"
        arrays[name] = value
        return {"array": name}
    if value is None or isinstance(value, (bool, int, float, str)):
        return {"value": value}
    if isinstance(value, (np.floating, np.integer)):
        return {"value": value.item()}
    if isinstance(value, (tuple, list)):
        return {"tuple" if isinstance(value, tuple) else "list": [_encode(v, arrays) for v in value]}
    if is_dataclass(value) and type(value) is SunInfo:
        return {"sun": {f.name: _encode(getattr(value, f.name), arrays) for f in fields(value)}}
    raise TypeError(f"cannot keep a {type(value).__name__} on disk")


def _decode(tree, z):
    if "array" in tree:
        return z[tree["array"]]
    if "value" in tree:
        return tree["value"]
    if "tuple" in tree:
        return tuple(_decode(t, z) for t in tree["tuple"])
    if "list" in tree:
        return [_decode(t, z) for t in tree["list"]]
    if "sun" in tree:
        from relightviewer.diffuse.sun import SunInfo

        return SunInfo(**{k: _decode(v, z) for k, v in tree["sun"].items()})
    raise ValueError(f"unknown entry {sorted(tree)}")


class ContentMemo:
    """A bounded, thread-safe memo of pure functions of arrays.

    Parameters
    ----------
    max_bytes : int
        Budget for the kept results (the sum of their array sizes).
    """

    def __init__(self, max_bytes: int = 128 << 20) -> None:
        self.max_bytes = int(max_bytes)
        self._entries: OrderedDict[bytes, tuple[object, int]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        #: look-ups answered from memory / from the disk cache / computed (tests, benchmarks)
        self.hits = 0
        self.disk_hits = 0
        self.misses = 0

    @staticmethod
    def key(name: str, arrays, params) -> bytes | None:
        """Digest of a computation: its name, ``repr(params)`` and every array's dtype, shape and
        bytes; ``None`` when the arrays are too large to be worth hashing."""
        arrays = [np.asarray(a) for a in arrays]
        if sum(a.nbytes for a in arrays) > MAX_INPUT_BYTES:
            return None
        h = hashlib.blake2b(digest_size=20)
        h.update(name.encode())
        h.update(repr(params).encode())
        for a in arrays:
            h.update(f"|{a.dtype.str}{a.shape}|".encode())
            h.update(memoryview(np.ascontiguousarray(a)).cast("B"))
        return h.digest()

    def get_or_compute(self, name: str, arrays, params, compute: Callable[[], object], *, disk: bool = False):
        """``compute()``'s result for these inputs, remembered (read-only) within the budget, and
        with ``disk`` also between runs (:func:`disk_dir`)."""
        key = self.key(name, arrays, params)
        if key is not None:
            with self._lock:
                hit = self._entries.get(key)
                if hit is not None:
                    self._entries.move_to_end(key)
                    self.hits += 1
                    return hit[0]
        path = self._disk_path(key) if disk else None
        loaded = _load(path) if path is not None else None
        if loaded is not None:
            result, size = _frozen(loaded)
            self.disk_hits += 1
        else:
            result, size = _frozen(compute())
            if path is not None:
                _save(path, result)
        with self._lock:
            self.misses += loaded is None
            if key is not None and size <= self.max_bytes // 4:
                old = self._entries.pop(key, None)
                self._bytes -= old[1] if old is not None else 0
                self._entries[key] = (result, size)
                self._bytes += size
                while self._bytes > self.max_bytes:
                    _, (_, dropped) = self._entries.popitem(last=False)
                    self._bytes -= dropped
        return result

    @staticmethod
    def _disk_path(key: bytes | None):
        folder = disk_dir() if key is not None else None
        if folder is None:
            return None
        digest = hashlib.blake2b(key + code_fingerprint().encode(), digest_size=16).hexdigest()
        return folder / f"v{_DISK_FORMAT}-{digest}.npz"

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
            self._bytes = 0

    def __len__(self) -> int:
        return len(self._entries)

    @property
    def nbytes(self) -> int:
        return self._bytes


def _load(path):
    """A result kept on disk, or ``None`` (absent, damaged, foreign: computed again)."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            tree = json.loads(str(z["__tree__"]))
            result = _decode(tree, {k: z[k] for k in z.files if k != "__tree__"})
        os.utime(path)  # recently used: kept longest
        return result
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_npz_atomically(path, arrays: dict, prefix: str) -> bool:
    """Write ``arrays`` to ``path`` as an ``.npz`` (no pickles) through a temporary file in the
    same folder (``prefix``…) and ``os.replace``, so a reader never sees half a file; the
    folder is made first.  ``False`` when it cannot be written (full, read-only: the temporary
    file is removed), so a cache only costs the next run the computation."""
    import tempfile

    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".npz", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
        return True
    except OSError:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        return False


def _save(path, result) -> None:
    """Keep ``result`` in ``path`` (atomically), then trim the folder to :data:`DISK_BUDGET`;
    a folder that cannot be written only costs the next run the computation."""
    arrays: dict = {}
    try:
        tree = _encode(result, arrays)
    except TypeError:
        return  # a result of a type the disk format does not hold stays in memory only
    if write_npz_atomically(path, {"__tree__": np.array(json.dumps(tree)), **arrays}, ".lighting-"):
        with contextlib.suppress(OSError):  # the folder listed while another process changes it
            _trim(path.parent)


def _trim(folder) -> None:
    entries = []
    for p in folder.glob("v*.npz"):
        try:
            st = p.stat()
        except OSError:
            continue  # removed by another process meanwhile
        entries.append((st.st_mtime_ns, st.st_size, p))
    total = sum(size for _, size, _ in entries)
    for _, size, p in sorted(entries, key=lambda e: e[0]):
        if total <= DISK_BUDGET:
            break
        try:
            p.unlink()
            total -= size
        except OSError:
            continue  # another process removed or holds it


#: The lighting session's memo (one per process; ``LIGHTING_MEMO.clear()`` frees it).
LIGHTING_MEMO = ContentMemo()
