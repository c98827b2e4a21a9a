"""Work arrays for the hot paths, shared by the UAVs of a mission.

A map-sized temporary costs page faults when numpy allocates it afresh, and arrays
per UAV cost memory and cache: eight UAVs each with their own planes of scratch push
each other out of the caches. A :class:`Scratch` holds one growing set of planes per
*purpose* (the metric refresh, the IG screen); a caller uses them within one call and
keeps no view. It is not thread-safe: a mission's UAVs run one at a time and share
one; missions run in parallel each have their own.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Scratch"]

# Views are kept per shape (footprint shapes repeat all mission long); this many at most.
_MAX_VIEWS = 4096
_DTYPE_NAMES: dict[type, str] = {}  # dtype -> its str, as the keys spell it


class Scratch:
    """Growing work arrays, by purpose and dtype."""

    def __init__(self) -> None:
        self._pool: dict[tuple[str, str], np.ndarray] = {}
        self._views: dict[tuple[str, str, int, tuple[int, ...]], list[np.ndarray]] = {}

    def planes(
        self, purpose: str, dtype: type, count: int, shape: tuple[int, ...]
    ) -> list[np.ndarray]:
        """``count`` contiguous work arrays of ``shape`` and ``dtype`` for ``purpose``.

        The same memory is handed out at the next call for the same purpose and
        dtype: use the arrays before then, and do not keep them.
        """
        # Called several times a step: the key is made without building a dtype or a
        # new tuple when it can be (a numpy shape is already a tuple of ints).
        name = _DTYPE_NAMES.get(dtype)
        if name is None:
            name = _DTYPE_NAMES[dtype] = np.dtype(dtype).str
        dims = shape if type(shape) is tuple else tuple(int(n) for n in shape)
        key = (purpose, name, count, dims)
        got = self._views.get(key)
        if got is not None:
            return got
        size = 1
        for n in key[3]:
            size *= n
        buf = self._pool.get(key[:2])
        if buf is None or buf.shape[0] < count or buf.shape[1] < size:
            old_count, old_size = (0, 0) if buf is None else buf.shape
            buf = np.empty((max(count, old_count), max(size, old_size)), dtype=dtype)
            self._pool[key[:2]] = buf
            # Views of the old buffer must not be handed out again.
            for k in [k for k in self._views if k[:2] == key[:2]]:
                del self._views[k]
        got = [buf[i, :size].reshape(key[3]) for i in range(count)]
        if len(self._views) >= _MAX_VIEWS:
            self._views.clear()
        self._views[key] = got
        return got
