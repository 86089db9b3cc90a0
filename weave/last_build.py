"""Reuse the most recent result of an expensive, deterministic build within one ``with reusing():`` block.

``weave-sim run`` builds a draft's tile in its geometry stage, again in its simulate stage and
once more for the Klems export's ballistic part: the same inputs, the same tile and scene.
Inside :func:`reusing`, a :class:`LastBuild` lets the later stages take the first one's result.
Outside such a block nothing is kept (a caller may change what it was given: a cached object
must not outlive the block that knows it is shared). Each cache holds one entry, and drops it
*before* a different build starts, so that the memory a build was planned for (:mod:`sim.budget`)
is never held twice by the cache; leaving the outermost block frees every entry.

Examples
--------
>>> cache = LastBuild()
>>> key = digest(np.arange(3), 0.5)
>>> with reusing():
...     cache.put(key, "tile")
...     cache.get(key), cache.get(digest(np.arange(3), 0.25))
('tile', None)
>>> cache.put(key, "tile"); cache.get(key) is None  # outside a block: nothing kept
True
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import weakref

import numpy as np

_depth = 0
_caches: weakref.WeakSet = weakref.WeakSet()


@contextlib.contextmanager
def reusing():
    """Within the block, identical builds (:class:`LastBuild` users) are done once; nested blocks share it."""
    global _depth
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0:
            for cache in list(_caches):
                cache.clear()


def digest(*parts) -> str:
    """A hex digest of arrays (dtype, shape and bytes), mappings of them (by sorted key) and
    JSON-able values, in order."""
    h = hashlib.blake2b(digest_size=20)

    def update(part):
        if isinstance(part, np.ndarray):
            a = np.ascontiguousarray(part)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(memoryview(a).cast("B"))
        elif isinstance(part, dict):
            for key in sorted(part):
                h.update(f"{key}=".encode())
                update(part[key])
        else:
            h.update(json.dumps(part, sort_keys=True, default=repr).encode())
        h.update(b"|")

    for part in parts:
        update(part)
    return h.hexdigest()


class LastBuild:
    """One cached result, kept only inside :func:`reusing`."""

    def __init__(self):
        self._key = None
        self._value = None
        _caches.add(self)

    def get(self, key: str):
        """The value stored under ``key``, or None (and then the stored entry is dropped)."""
        if _depth and key == self._key:
            return self._value
        self.clear()
        return None

    def put(self, key: str, value) -> None:
        """Keep ``value`` under ``key`` (inside a :func:`reusing` block; else nothing is kept)."""
        if _depth:
            self._key, self._value = key, value

    def clear(self) -> None:
        """Drop the entry (frees what it holds once no caller keeps it)."""
        self._key = self._value = None
