"""A small bounded cache of a stage's result across bakes (docs/design.md §9).

An interactive re-bake changes a setting or two; the hurt loop (its motion graph, its
random walk and its variation) depends only on the reaction clip's content, the loop
range, its length and the few settings it reads.  :class:`Memo` keeps the last few
results of such a pure function and returns a copy of one when all of these are equal:

* the clip, by a digest of its whole content (every array, the skeleton, rate, space,
  name and warnings), so an edited clip never reuses an entry;
* the plain arguments (lengths, rates), by equality of their ``repr``;
* every attribute the function read of the tracked objects (the settings, the ranges),
  recorded while it ran (:class:`_Reads`), by equality of their ``repr`` (so ``-0.0``
  differs from ``0.0``, and a setting read only on some paths is compared only when it
  was read).  A read of anything but a plain value (a number, a string, None, a tuple
  of these), or a method call, makes the result uncacheable: it is returned, not kept.

Results are deep-copied in and out, so a caller that edits its result in place cannot
change what a later bake gets.
"""

from __future__ import annotations

import copy
import hashlib
from collections import OrderedDict

import numpy as np

from ..motion import Motion

MAX_ENTRIES = 4


def motion_digest(motion: Motion) -> str:
    """A SHA-256 over everything ``motion`` holds (arrays by their bytes, dtype and
    shape; the skeleton; fps, up, unit, forward, name, warnings).  Does not mutate it."""
    h = hashlib.sha256()
    sk = motion.skeleton
    arrays = (motion.translations, motion.rotations, sk.parents, sk.offsets, sk.end_sites, sk.position_channels)
    for a in arrays:
        a = np.ascontiguousarray(a if a is not None else np.zeros(0))
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(memoryview(a).cast("B"))
    h.update(repr((sk.names, sk.rot_orders, sk.channel_layout, motion.fps, motion.up, motion.unit,
                   motion.forward, motion.name, [str(w) for w in motion.warnings])).encode())
    return h.hexdigest()


def _plain(value) -> bool:
    if value is None or isinstance(value, (bool, int, float, str, np.integer, np.floating, np.bool_)):
        return True
    return isinstance(value, tuple) and all(_plain(v) for v in value)


class _Reads:
    """Stands in for an object (the settings, the ranges) and records each attribute
    read with the ``repr`` of its value; ``plain`` turns False on a read of anything
    else (a method, an object)."""

    def __init__(self, of):
        self.__dict__.update(_of=of, _seen={}, plain=True)

    def __getattr__(self, name):
        value = getattr(self._of, name)
        if _plain(value):
            self._seen[name] = repr(value)
        else:
            self.__dict__["plain"] = False
        return value

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self._of).__name__} is read-only here")


class Memo:
    """Up to ``size`` results of one function, least recently used dropped first (see
    the module doc).  ``hits`` and ``misses`` count the calls answered from it and not."""

    def __init__(self, size: int = MAX_ENTRIES):
        self.size = int(size)
        self._entries = OrderedDict()   # (digest, plain repr) -> list of (reads, result)
        self.hits = self.misses = 0

    def clear(self) -> None:
        """Forget every result (the counts too)."""
        self._entries.clear()
        self.hits = self.misses = 0

    def __len__(self) -> int:
        return sum(len(v) for v in self._entries.values())

    def call(self, fn, motion: Motion, plain: tuple, tracked: tuple):
        """``fn(motion, *plain, *tracked)`` (each of ``tracked`` seen through
        :class:`_Reads`), or a copy of its result for equal inputs (module doc).
        Mutates none of its inputs."""
        key = (fn.__module__, fn.__qualname__, motion_digest(motion), repr(plain))
        for reads, result in self._entries.get(key, ()):
            if all(repr(getattr(obj, name)) == value for obj, seen in zip(tracked, reads)
                   for name, value in seen.items()):
                self.hits += 1
                self._entries.move_to_end(key)
                return copy.deepcopy(result)
        self.misses += 1
        proxies = tuple(_Reads(obj) for obj in tracked)
        result = fn(motion, *plain, *proxies)
        if all(p.plain for p in proxies):
            self._keep(key, tuple(dict(p._seen) for p in proxies), copy.deepcopy(result))
        return result

    def _keep(self, key, reads, result) -> None:
        self._entries.setdefault(key, []).append((reads, result))
        self._entries.move_to_end(key)
        while len(self) > self.size:
            oldest = next(iter(self._entries))
            self._entries[oldest].pop(0)
            if not self._entries[oldest]:
                del self._entries[oldest]
