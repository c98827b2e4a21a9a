"""The process that compresses and writes ``belief_steps.bin`` for a running mission.

Run as a script, without site (it starts in milliseconds: it needs only the standard
library and ``zstandard``, from the folder given), in a session of its own (a Ctrl-C
meant for the mission does not cut it short)::

    python -I -S _belief_sink.py FILE RING_FD RING_BYTES ZSTANDARD_FOLDER

The mission writes each record's payload — the change of each cell's byte, raw —
into a ring of shared memory (the file ``RING_FD``: :data:`RING_HEAD` bytes, then
``RING_BYTES`` of payloads) and sends its :data:`HANDOVER` head on stdin: the
record's head (:data:`RECORD`, its last field the raw payload's length) and where the
payload starts in the ring. This process compresses the payload (a zstd frame),
appends the record to FILE, flushing at every step's end marker, and marks the
payload consumed (the ring's first u64), so that the mission may write over it.

At end of input (the mission closed the pipe, or died) it writes what it has and
exits: a crashed mission keeps every step it handed over. The file's header is
written by the mission before this process starts.
"""

from __future__ import annotations

import mmap
import os
import struct
import sys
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


def _read(stream: object, n: int) -> bytes | None:
    data = stream.read(n)  # type: ignore[attr-defined]
    return data if len(data) == n else None


def sink(path: str, ring_fd: int, ring_bytes: int, compressor: Any) -> None:
    """Turn the mission's hand-overs into records appended to ``path``, each payload
    compressed by ``compressor`` (a ``zstandard.ZstdCompressor``)."""
    source = sys.stdin.buffer
    ring = mmap.mmap(ring_fd, RING_HEAD + ring_bytes)
    payloads = memoryview(ring)[RING_HEAD:]
    with open(path, "ab") as out:
        while (head := _read(source, HANDOVER.size)) is not None:
            *fields, start = HANDOVER.unpack(head)
            n = fields[-1]
            payload = b""
            if n:
                at = start % ring_bytes
                payload = compressor.compress(payloads[at : at + n])
                _CONSUMED.pack_into(ring, 0, start + n)  # the mission may write over it
            fields[-1] = len(payload)
            out.write(RECORD.pack(*fields) + payload)
            if fields[1] == STEP_END:
                out.flush()


if __name__ == "__main__":
    sys.path.insert(0, sys.argv[4])
    import zstandard

    try:
        sink(
            sys.argv[1],
            int(sys.argv[2]),
            int(sys.argv[3]),
            zstandard.ZstdCompressor(level=ZSTD_LEVEL),
        )
    except OSError as exc:  # a full disk: the mission reports it (its summary says)
        print(f"belief_steps: {exc}", file=sys.stderr)
        sys.exit(1)
    # The file is closed: skip the interpreter's clean-up, which the mission's last
    # step (closing the run folder) would otherwise wait for.
    os._exit(0)
