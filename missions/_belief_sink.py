"""The process that takes the byte changes of a running mission's maps, compresses them
and writes ``belief_steps.bin``.

Run as a script, without site (it needs only the standard library, ``zstandard`` and
the compiled ``byte_changes`` kernel, or numpy where that is not built, from the
folders given), in a session of its own (a Ctrl-C meant for the mission does not cut
it short)::

    python -I -S _belief_sink.py FILE RING_FD RING_BYTES ROWS COLS UAVS KERNEL FOLDERS

The mission copies the bytes of each changed box of a map into a ring of shared
memory (the file ``RING_FD``: :data:`RING_HEAD` bytes, then ``RING_BYTES`` of boxes)
and sends its :data:`HANDOVER` head on stdin: the record's head (:data:`RECORD`, its
last field the box's cells) and where the box starts in the ring. This process keeps
what a reader of the file holds of each map (``UAVS`` maps of ``ROWS`` × ``COLS``
and the truth): it turns the box's bytes into their changes from that, in the ring,
cuts the box to the one of the changes that are not zero (where that cuts a quarter
of its cells), compresses them (a zstd frame), appends the record to FILE, flushing
at every step's end marker, and marks the box consumed (the ring's first u64), so
that the mission may write over it. The work is this process's, on the other core:
the mission only copies bytes.

``KERNEL`` is the file of ``autonomy._exact`` (empty: numpy does the changes);
``FOLDERS`` where ``zstandard`` (and numpy) are, joined by ``os.pathsep``.

At end of input (the mission closed the pipe, or died) it writes what it has and
exits: a crashed mission keeps every step it handed over. The file's header is
written by the mission before this process starts.
"""

from __future__ import annotations

import importlib.util
import mmap
import os
import struct
import sys
from collections.abc import Callable
from typing import Any

# Kept equal to missions.belief_steps (a test checks).
RECORD = struct.Struct("<iiHHHHHHHHI")
STEP_END = -2
HANDOVER = struct.Struct(RECORD.format + "Q")
RING_HEAD = 64  # bytes before the payloads: the u64 count of bytes consumed
# zstd at level 1 compresses a team's byte changes three times as fast as zlib's
# fastest (run-length matching at level 1: 370 against 120 MB/s on a 4-UAV team
# fusing whole maps) into files as small, so that this process keeps up with the
# fastest mission on the second core.
ZSTD_LEVEL = 1
_CONSUMED = struct.Struct("<Q")

# (box, held, cols, r0, r1, c0, c1) -> the box of the nonzero changes, moved to the
# start of box: kernels.byte_changes, or numpy's.
Changes = Callable[[Any, Any, int, int, int, int, int], tuple[int, int, int, int]]


def _read(stream: object, n: int) -> bytes | None:
    data = stream.read(n)  # type: ignore[attr-defined]
    return data if len(data) == n else None


def sink(
    path: str,
    ring_fd: int,
    ring_bytes: int,
    held: list[Any],
    cols: int,
    changes: Changes,
    compressor: Any,
) -> None:
    """Turn the mission's hand-overs into records appended to ``path``: each box's
    bytes into their changes by ``changes`` from what a reader holds of the map
    (``held[uav]``, writable bytes ``cols`` wide; the truth's last), then compressed
    by ``compressor`` (a ``zstandard.ZstdCompressor``)."""
    source = sys.stdin.buffer
    ring = mmap.mmap(ring_fd, RING_HEAD + ring_bytes)
    payloads = memoryview(ring)[RING_HEAD:]
    with open(path, "ab") as out:
        while (head := _read(source, HANDOVER.size)) is not None:
            step, uav, r0, r1, c0, c1, *fields, start = HANDOVER.unpack(head)
            n = fields[-1]
            payload = b""
            if n:
                at = start % ring_bytes
                box = payloads[at : at + n]
                r0, r1, c0, c1 = changes(box, held[uav], cols, r0, r1, c0, c1)
                if kept := (r1 - r0) * (c1 - c0):
                    payload = compressor.compress(box[:kept])
                _CONSUMED.pack_into(ring, 0, start + n)  # the mission may write over it
            fields[-1] = len(payload)
            out.write(RECORD.pack(step, uav, r0, r1, c0, c1, *fields) + payload)
            if uav == STEP_END:
                out.flush()


def numpy_changes(
    box: Any, held: Any, cols: int, r0: int, r1: int, c0: int, c1: int
) -> tuple[int, int, int, int]:
    """numpy's ``byte_changes`` (where the kernel is not built): ``box`` (the box's
    bytes, row after row) becomes their changes from ``held`` (one map, 2-D; modulo
    256), which then holds the bytes. Returns the smallest box holding every nonzero
    change, whose changes are then at the start of ``box``, row after row; empty (at
    the top-left cell) if none is. Where the cut would keep more than three quarters of
    the cells, the whole box, unmoved (the move would cost more than the compression
    saves)."""
    import numpy as np

    changes = np.frombuffer(box, np.uint8, count=(r1 - r0) * (c1 - c0)).reshape(r1 - r0, c1 - c0)
    reader = held[r0:r1, c0:c1]
    np.subtract(changes, reader, out=changes)
    np.add(reader, changes, out=reader)  # held + (q - held) = q, modulo 256
    rows = np.flatnonzero(changes.any(axis=1))
    if not rows.size:
        return r0, r0, c0, c0
    cut = np.flatnonzero(changes[rows[0] : rows[-1] + 1].any(axis=0))
    t0, t1, u0, u1 = int(rows[0]), int(rows[-1]) + 1, int(cut[0]), int(cut[-1]) + 1
    if 4 * (t1 - t0) * (u1 - u0) > 3 * changes.size:
        return r0, r1, c0, c1
    tight = changes[t0:t1, u0:u1].copy()
    changes.reshape(-1)[: tight.size] = tight.ravel()
    return r0 + t0, r0 + t1, c0 + u0, c0 + u1


def kernel_changes(kernel_file: str) -> Changes:
    """The compiled ``byte_changes`` from its module's file (loaded as it is: the
    ``autonomy`` package, and numpy with it, is not imported)."""
    spec = importlib.util.spec_from_file_location("autonomy._exact", kernel_file)
    if spec is None or spec.loader is None:
        raise ImportError(f"no module in {kernel_file}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.byte_changes


def _held(maps: int, rows: int, cols: int, numpy: bool) -> list[Any]:
    """What a reader holds of each map, zero before its first record: 2-D arrays where
    numpy does the changes, else bytes (the kernel's buffers)."""
    if numpy:
        import numpy as np

        return list(np.zeros((maps, rows, cols), np.uint8))
    return [bytearray(rows * cols) for _ in range(maps)]


def main(argv: list[str]) -> None:
    path, ring_fd, ring_bytes, rows, cols, uavs, kernel_file, folders = argv
    sys.path[:0] = folders.split(os.pathsep)
    import zstandard

    changes: Changes = numpy_changes
    if kernel_file:
        try:
            changes = kernel_changes(kernel_file)
        except (ImportError, OSError):  # a build not for this interpreter: numpy's
            pass
    held = _held(int(uavs) + 1, int(rows), int(cols), numpy=changes is numpy_changes)
    try:
        sink(
            path,
            int(ring_fd),
            int(ring_bytes),
            held,
            int(cols),
            changes,
            zstandard.ZstdCompressor(level=ZSTD_LEVEL),
        )
    except OSError as exc:  # a full disk: the mission reports it (its summary says)
        print(f"belief_steps: {exc}", file=sys.stderr)
        sys.exit(1)
    # The file is closed: skip the interpreter's clean-up, which the mission's last
    # step (closing the run folder) would otherwise wait for.
    os._exit(0)


if __name__ == "__main__":
    main(sys.argv[1:])
