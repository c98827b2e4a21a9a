"""The process that compresses and writes ``belief_steps.bin`` for a running mission.

Run as a script (standard library only, without site: it starts in milliseconds), in
a session of its own (a Ctrl-C meant for the mission does not cut it short)::

    python -I -S _belief_sink.py FILE RING_FD RING_BYTES

The mission writes each record's payload — the change of each cell's byte, raw —
into a ring of shared memory (the file ``RING_FD``: :data:`RING_HEAD` bytes, then
``RING_BYTES`` of payloads) and sends its :data:`HANDOVER` head on stdin: the
record's head (:data:`RECORD`, its last field the raw payload's length) and where the
payload starts in the ring. This process compresses the payload, appends the record
to FILE, flushing at every step's end marker, and marks the payload consumed (the
ring's first u64), so that the mission may write over it.

At end of input (the mission closed the pipe, or died) it writes what it has and
exits: a crashed mission keeps every step it handed over. The file's header is
written by the mission before this process starts.
"""

from __future__ import annotations

import mmap
import os
import struct
import sys
import zlib

# Kept equal to missions.belief_steps (a test checks).
RECORD = struct.Struct("<iiHHHHHHHHI")
STEP_END = -2
HANDOVER = struct.Struct(RECORD.format + "Q")
RING_HEAD = 64  # bytes before the payloads: the u64 count of bytes consumed
LEVEL = 1
# Run-length matching only: the byte changes are mostly runs of zeros, and a map's
# cells change together. Against zlib's default matching at level 1 it compresses a
# team's records 1.2-1.5x as fast and into files as small or smaller (a team fusing
# whole maps: 8 % larger), which keeps this process up with a fast mission. The
# output is a zlib stream all the same.
STRATEGY = zlib.Z_RLE
_CONSUMED = struct.Struct("<Q")


def _read(stream: object, n: int) -> bytes | None:
    data = stream.read(n)  # type: ignore[attr-defined]
    return data if len(data) == n else None


def sink(path: str, ring_fd: int, ring_bytes: int) -> None:
    """Turn the mission's hand-overs into records appended to ``path``."""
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
                z = zlib.compressobj(LEVEL, zlib.DEFLATED, zlib.MAX_WBITS, 8, STRATEGY)
                payload = z.compress(payloads[at : at + n]) + z.flush()
                _CONSUMED.pack_into(ring, 0, start + n)  # the mission may write over it
            fields[-1] = len(payload)
            out.write(RECORD.pack(*fields) + payload)
            if fields[1] == STEP_END:
                out.flush()


if __name__ == "__main__":
    try:
        sink(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
    except OSError as exc:  # a full disk: the mission reports it (its summary says)
        print(f"belief_steps: {exc}", file=sys.stderr)
        sys.exit(1)
    # The file is closed: skip the interpreter's clean-up, which the mission's last
    # step (closing the run folder) would otherwise wait for.
    os._exit(0)
