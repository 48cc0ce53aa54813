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
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable

import numpy as np

__all__ = ["ContentMemo", "LIGHTING_MEMO", "MAX_INPUT_BYTES"]

#: Array inputs above this size are computed without looking up or keeping anything.
MAX_INPUT_BYTES = 64 << 20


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
        #: look-ups answered from memory / computed (tests, benchmarks)
        self.hits = 0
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

    def get_or_compute(self, name: str, arrays, params, compute: Callable[[], object]):
        """``compute()``'s result for these inputs, remembered (read-only) within the budget."""
        key = self.key(name, arrays, params)
        if key is not None:
            with self._lock:
                hit = self._entries.get(key)
                if hit is not None:
                    self._entries.move_to_end(key)
                    self.hits += 1
                    return hit[0]
        result, size = _frozen(compute())
        with self._lock:
            self.misses += 1
            if key is not None and size <= self.max_bytes // 4:
                old = self._entries.pop(key, None)
                self._bytes -= old[1] if old is not None else 0
                self._entries[key] = (result, size)
                self._bytes += size
                while self._bytes > self.max_bytes:
                    _, (_, dropped) = self._entries.popitem(last=False)
                    self._bytes -= dropped
        return result

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
            self._bytes = 0

    def __len__(self) -> int:
        return len(self._entries)

    @property
    def nbytes(self) -> int:
        return self._bytes


#: The lighting session's memo (one per process; ``LIGHTING_MEMO.clear()`` frees it).
LIGHTING_MEMO = ContentMemo()
