"""The ring of shared memory a mission hands its quantised maps through: positions,
wrapping, waiting for the recording process, and what that process sees."""

from __future__ import annotations

import mmap
import os
import sys

import numpy as np
import pytest

from autonomy import kernels
from missions import belief_ring
from missions._belief_sink import HANDOVER, RING_HEAD
from missions.belief_ring import BeliefRing, shared_file
from tests.conftest import needs_kernel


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


def _consumed_on_call(consumed, n, call):
    """A ``wait`` for the ring, and its calls: the process consumes the first ``n``
    bytes on the ``call``-th call."""
    calls = []

    def wait():
        calls.append(1)
        if len(calls) == call:
            consumed[0] = n
        return True

    return wait, calls


@pytest.fixture(params=[pytest.param("compiled", marks=needs_kernel), "numpy"])
def either_fill(request, monkeypatch):
    """BeliefRing.fill by the compiled ring_records, then by numpy."""
    if request.param == "numpy":
        monkeypatch.setattr(kernels, "ring_records", None)
    return request.param


def _fill(ring, boxes, q):
    """ring.fill of ``q``'s boxes, heads unpacked: (how many done, their starts)."""
    heads, done = ring.fill(boxes, q, 1, 0, (0, 0, 0, 0))
    return done, [h[-1] for h in HANDOVER.iter_unpack(heads)]


def test_boxes_follow_one_another_and_wrap_to_the_start(small_ring, either_fill):
    ring, consumed, cells = small_ring
    q = np.repeat(np.arange(1, 11, dtype=np.uint8), 10).reshape(10, 10)  # row k: k + 1
    rows = [(slice(k, k + 3), slice(0, 10)) for k in (0, 3, 6)]  # 30 bytes each
    assert _fill(ring, rows, q) == (3, [0, 30, 60])
    consumed[0] = 60  # the process took the first two
    box = (slice(7, 10), slice(0, 10))
    assert _fill(ring, [box], q) == (0, [])  # seen once the writer looks for room:
    ring.wait_for_room(lambda: pytest.fail("waited with room freed"))
    assert _fill(ring, [box], q) == (1, [100])  # 90 + 30 runs past the end: at 0 again
    np.testing.assert_array_equal(cells[:30], q[7:].ravel())
    np.testing.assert_array_equal(cells[30:90], q[3:9].ravel())


def test_a_full_ring_waits_for_the_process_and_gives_up_when_it_is_gone(small_ring, either_fill):
    ring, consumed, cells = small_ring
    q = np.full((10, 10), 7, np.uint8)
    box = (slice(0, 5), slice(0, 10))  # 50 bytes
    assert _fill(ring, [box, box, box], q) == (2, [0, 50])
    wait, calls = _consumed_on_call(consumed, 50, 3)
    ring.wait_for_room(wait)
    assert len(calls) == 3
    assert _fill(ring, [box], q) == (1, [100])  # at 0 again
    assert (cells[:50] == 7).all()
    assert _fill(ring, [box], q) == (0, [])
    with pytest.raises(OSError, match="gone"):
        ring.wait_for_room(lambda: False)


def test_fill_refuses_a_box_with_steps_or_past_half_the_ring_and_writes_nothing(
    small_ring, either_fill
):
    ring, _, cells = small_ring
    q = np.full((10, 17), 7, np.uint8)
    fine = (slice(0, 1), slice(0, 4))
    with pytest.raises(ValueError, match=r"a changed box with steps, \(slice\(0, 4, 2\)"):
        ring.fill([fine, (slice(0, 4, 2), slice(0, 4))], q, 1, 0, (0, 0, 0, 0))
    with pytest.raises(ValueError, match="51 bytes: at most half the ring's 100"):
        ring.fill([fine, (slice(0, 3), slice(0, 17))], q, 1, 0, (0, 0, 0, 0))
    assert ring._next == 0 and not cells.any()


@needs_kernel
def test_the_compiled_fill_writes_and_heads_what_numpys_does(monkeypatch):
    # Two rings of 100 bytes, one filled by the kernel, one by numpy: the same bytes
    # at the same places, the same heads, the same stop where the ring is full.
    monkeypatch.setattr(belief_ring, "_MIN_BYTES", 0)
    quantised = np.arange(7 * 9, dtype=np.uint8).reshape(7, 9) + 1
    boxes = [
        (slice(1, 4), slice(2, 8)),  # 18 bytes
        (slice(0, 0), slice(0, 0)),  # an empty box: a head, no bytes
        (slice(5, None), slice(-3, None)),  # slices as numpy bounds them: 6 bytes
        (slice(3, 1), slice(0, 9)),  # empty: stop before start
        (slice(0, 7), slice(0, 5)),  # 35 bytes
        (slice(0, 5), slice(0, 9)),  # 45 bytes: past the end, from the start again
        (slice(2, 7), slice(1, 8)),  # 35 bytes: no room left
        (slice(0, 1), slice(0, 1)),
    ]
    rings = []
    for _ in range(2):
        fd = shared_file()
        rings.append((BeliefRing(fd, 100), fd))
    try:
        (fast, _), (slow, _) = rings
        slow._free_until = fast._free_until = 150  # the process has consumed 50 bytes
        got = fast.fill(boxes, quantised, 7, 2, (1, 2, 3, 4))
        want = slow._fill_numpy(boxes, quantised, (7, 2, 1, 2, 3, 4))
        assert got == want and got[1] == 6
        assert fast._next == slow._next == 145
        np.testing.assert_array_equal(fast._bytes, slow._bytes)
        assert fast._bytes.any()
    finally:
        for ring, fd in rings:
            ring.close()
            os.close(fd)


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
