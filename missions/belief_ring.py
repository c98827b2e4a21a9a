"""The shared memory through which a mission hands its maps' cells to the process that
records them (:mod:`missions._belief_sink`): a ring of bytes, one a cell.

The mission writes a map's changed boxes into it (:meth:`BeliefRing.fill`) and tells
the process where they start; the process marks bytes consumed as it compresses
them, and the mission writes over consumed bytes only. Positions count bytes from the
ring's creation and only grow; a box that would run past the ring's end starts again
at its beginning.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import mmap
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from autonomy import kernels
from autonomy.boxes import Box
from missions._belief_sink import HANDOVER, RING_HEAD

__all__ = ["BeliefRing", "shared_file"]

# Room for a team fusing whole maps to fly on while the recording process catches up
# (with 2 MiB it waited on the ring during the run; with 4 MiB it did not). Each
# fresh page of shared memory costs this VM about 3.4 µs on its first write, and a
# larger ring is more of them: a 4-UAV Bayes team's recording cost +30–35 ms with
# 4 MiB against +76–78 ms with 16 MiB (two rounds of nine alternated runs), when the
# mission paid for them. They are now mapped ahead on a thread (below).
_MIN_BYTES = 4 << 20
_WAIT_S = 0.0005
# madvise(MADV_POPULATE_WRITE), Linux 5.14 and later: every page of a mapping
# allocated and mapped for writing, in one call (3.1–3.7 ms for 4 MiB here). Made
# through ctypes, which lets go of the GIL for it, on a thread of its own: the pages
# are mapped on the other core while the mission starts.
_MADV_POPULATE_WRITE = 23


def shared_file() -> int:
    """A file descriptor of an anonymous file for a ring: one in memory where the
    system has them (Linux), else an unlinked temporary file."""
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create("uavsense-belief-ring")
    else:
        with tempfile.TemporaryFile() as f:
            fd = os.dup(f.fileno())
    return fd


class BeliefRing:
    """A ring of at least ``min_bytes`` bytes (4 MiB if more) in the file ``fd``
    (from :func:`shared_file`; sized here, and not closed by :meth:`close`).

    Parameters
    ----------
    fd : int
    min_bytes : int
        Twice the largest box that will be filled in at least.

    Attributes
    ----------
    size : int
        Its size in bytes (the head before them not counted).
    """

    def __init__(self, fd: int, min_bytes: int) -> None:
        self.size = max(min_bytes, _MIN_BYTES)
        os.ftruncate(fd, RING_HEAD + self.size)
        self._map = mmap.mmap(fd, RING_HEAD + self.size)
        self._consumed = np.frombuffer(self._map, np.uint64, count=1)
        self._bytes = np.frombuffer(self._map, np.uint8, count=self.size, offset=RING_HEAD)
        self._next = 0  # where the next box goes
        self._free_until = self.size  # bytes before this position may be written
        self._mapping_ahead: threading.Thread | None = None

    def map_ahead(self) -> None:
        """Map every page of the ring for writing now, on a thread (the other core),
        so that the mission's first write of each costs it nothing. Called after the
        recording process is started: mapping the pages holds up starting a process
        meanwhile. Where the system cannot (not Linux, or before 5.14), each page is
        mapped on its first write instead."""
        if sys.platform != "linux" or self._mapping_ahead is not None:
            return
        try:
            madvise = _madvise()
        except (OSError, AttributeError):  # no C library to be found through ctypes
            return
        address = self._consumed.ctypes.data  # the mapping's start: page-aligned
        self._mapping_ahead = threading.Thread(
            target=madvise,
            args=(address, RING_HEAD + self.size, _MADV_POPULATE_WRITE),
            name="uavsense-ring-pages",
            daemon=True,
        )
        self._mapping_ahead.start()

    def fill(
        self,
        boxes: Sequence[Box],
        quantised: np.ndarray,
        step: int,
        uav: int,
        footprint: tuple[int, int, int, int],
    ) -> tuple[bytes, int]:
        """Each box of a map's bytes into the ring in turn, after the last one (a box
        that would run past the ring's end starts again at its beginning), as far as
        the ring has room. In one call of the compiled ``ring_records`` where it is
        built, else box by box in numpy: the same bytes, heads and stop.

        Parameters
        ----------
        boxes : sequence of (slice, slice)
            Of step 1, each of at most half the ring (else ValueError, and nothing is
            written).
        quantised : ndarray of uint8, shape (rows, cols)
            The map's bytes.
        step, uav : int
        footprint : (int, int, int, int)
            The heads' fields.

        Returns
        -------
        heads : bytes
            The boxes' hand-over heads (``HANDOVER``), to send in this order.
        done : int
            How many boxes are in the ring: fewer than ``len(boxes)`` where the next
            one found no room (the recording process is behind; see
            :meth:`wait_for_room`).
        """
        head = (step, uav, *footprint)
        if kernels.ring_records is None or not kernels.readable(quantised, np.uint8):
            return self._fill_numpy(boxes, quantised, head)
        rows, cols = quantised.shape
        heads, self._next, done = kernels.ring_records(
            self._bytes, self._next, self._free_until, quantised, rows, cols, boxes, *head
        )
        return heads, done

    def _fill_numpy(
        self, boxes: Sequence[Box], quantised: np.ndarray, head: tuple[int, ...]
    ) -> tuple[bytes, int]:
        """:meth:`fill` where the kernel is not built (``head``: step, uav and the
        footprint)."""
        step, uav, *footprint = head
        bounds = [kernels.bounds(*box, quantised.shape) for box in boxes]
        for box, b in zip(boxes, bounds, strict=True):
            if b is None:  # none a mission makes
                raise ValueError(f"a changed box with steps, {box}, cannot be recorded")
            if 2 * (n := (b[1] - b[0]) * (b[3] - b[2])) > self.size:  # could wait for ever
                raise ValueError(f"{n} bytes: at most half the ring's {self.size} at a time")
        heads = []
        for r0, r1, c0, c1 in filter(None, bounds):
            n, start = (r1 - r0) * (c1 - c0), 0
            if n:
                start = self._next
                if (at := start % self.size) + n > self.size:
                    start, at = start + self.size - at, 0
                if start + n > self._free_until:
                    break
                room = self._bytes[at : at + n].reshape(r1 - r0, c1 - c0)
                np.copyto(room, quantised[r0:r1, c0:c1])
                self._next = start + n
            heads.append(HANDOVER.pack(step, uav, r0, r1, c0, c1, *footprint, n, start))
        return b"".join(heads), len(heads)

    def wait_for_room(self, wait: Callable[[], bool]) -> None:
        """After :meth:`fill` stopped short: take the room the recording process has
        freed since, calling ``wait()`` while it has freed none (False: it is gone,
        and OSError is raised)."""
        while (free := int(self._consumed[0]) + self.size) == self._free_until:
            if not wait():
                raise OSError("the recording process is gone")
            time.sleep(_WAIT_S)
        self._free_until = free

    def close(self) -> None:
        """Unmap it (once the last view of it is gone, if some are still held)."""
        if self._mapping_ahead is not None:
            self._mapping_ahead.join()
        del self._consumed, self._bytes
        with contextlib.suppress(BufferError):
            self._map.close()


@functools.cache
def _madvise() -> Callable[[int, int, int], int]:
    """The system's madvise(address, length, advice), through ctypes (which lets go of
    the GIL for the call). Where the system has no MADV_POPULATE_WRITE (before Linux
    5.14) it fails, and each page is then mapped on its first write as before."""
    madvise = ctypes.CDLL(None, use_errno=True).madvise
    madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    madvise.restype = ctypes.c_int
    return madvise
