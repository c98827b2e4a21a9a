"""The ring of shared memory a mission hands its quantised maps through: positions,
wrapping, waiting for the recording process, and what that process sees."""

from __future__ import annotations

import mmap
import os
import sys

import numpy as np
import pytest

from missions import belief_ring
from missions._belief_sink import RING_HEAD
from missions.belief_ring import BeliefRing, shared_file


@pytest.fixture
def small_ring(monkeypatch):
    """A ring of 100 bytes and a second mapping of it, as the recording process has."""
    monkeypatch.setattr(belief_ring, "_MIN_BYTES", 0)
    fd = shared_file()
    ring = BeliefRing(fd, 100)
    other = mmap.mmap(fd, RING_HEAD + 100)
    consumed = np.frombuffer(other, np.uint64, count=1)
    cells = np.frombuffer(other, np.uint8, count=100, offset=RING_HEAD)
    yield ring, consumed, cells
    ring.close()
    os.close(fd)


def test_boxes_follow_one_another_and_wrap_to_the_start(small_ring):
    ring, consumed, cells = small_ring
    never = lambda: pytest.fail("waited with room left")  # noqa: E731
    starts = []
    for value in (1, 2, 3):
        start, room = ring.reserve(30, never)
        room[:] = value
        starts.append(start)
    assert starts == [0, 30, 60]
    consumed[0] = 60  # the process took the first two
    start, room = ring.reserve(30, never)  # 90 + 30 runs past the end: at 0 again
    room[:] = 4
    assert start == 100
    assert (cells[:30] == 4).all() and (cells[30:60] == 2).all() and (cells[60:90] == 3).all()


def test_a_full_ring_waits_for_the_process_and_gives_up_when_it_is_gone(small_ring):
    ring, consumed, _ = small_ring
    ring.reserve(50, lambda: True)
    ring.reserve(50, lambda: True)
    calls = []

    def process_takes_the_first_box():
        calls.append(1)
        if len(calls) == 3:
            consumed[0] = 50
        return True

    start, _ = ring.reserve(50, process_takes_the_first_box)
    assert start == 100 and len(calls) == 3
    with pytest.raises(OSError, match="gone"):
        ring.reserve(50, lambda: False)


def test_a_box_of_more_than_half_the_ring_is_refused(small_ring):
    ring, _, _ = small_ring
    with pytest.raises(ValueError, match="at most half"):
        ring.reserve(51, lambda: True)


def _resident_pages(ring: BeliefRing) -> list[int]:
    """Whether each page of the ring's mapping is in memory (Linux's mincore)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    libc.mincore.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
    length = RING_HEAD + ring.size
    pages = -(-length // mmap.PAGESIZE)
    vec = (ctypes.c_ubyte * pages)()
    assert libc.mincore(ring._consumed.ctypes.data, length, vec) == 0, ctypes.get_errno()
    return [v & 1 for v in vec]


def test_the_ring_is_mapped_ahead_on_a_thread_and_closes_after_it():
    # A fresh ring has no page in memory (the mission would pay for each on its first
    # write); mapped ahead, every page is, and close() waits for the thread.
    fd = shared_file()
    ring = BeliefRing(fd, 0)
    thread = None
    try:
        if sys.platform != "linux":  # nothing to map ahead with: the pages fault as before
            ring.map_ahead()
            assert ring._mapping_ahead is None
            return
        assert not any(_resident_pages(ring))
        ring.map_ahead()
        thread = ring._mapping_ahead
        assert thread is not None and thread.name == "uavsense-ring-pages"
        thread.join(10)
        assert all(_resident_pages(ring))
        ring.map_ahead()  # once is enough
        assert ring._mapping_ahead is thread
    finally:
        ring.close()
        os.close(fd)
    assert thread is None or not thread.is_alive()
