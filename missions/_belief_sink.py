"""The process that compresses and writes ``belief_steps.bin`` for a running mission.

Run as a script (standard library only, so it starts in milliseconds), in a session of
its own (a Ctrl-C meant for the mission does not cut it short):
``python -I _belief_sink.py FILE``. It reads records from stdin — the head of
:data:`missions.belief_steps.RECORD` with the raw payload's length, then the payload —
and writes each to FILE with its payload zlib-compressed, flushing at every step's end
marker. At end of input (the mission closed the pipe, or died) it writes what it has
and exits: a crashed mission keeps every step it sent.

The file's header is written by the mission before this process starts.
"""

from __future__ import annotations

import os
import struct
import sys
import zlib

# Kept equal to missions.belief_steps.RECORD, _LEVEL and STEP_END (a test checks).
RECORD = struct.Struct("<iiHHHHHHHHI")
LEVEL = 1
STEP_END = -2


def _read(stream: object, n: int) -> bytes | None:
    data = stream.read(n)  # type: ignore[attr-defined]
    return data if len(data) == n else None


def sink(path: str) -> None:
    """Copy records from stdin to ``path`` (appended), compressing their payloads."""
    source = sys.stdin.buffer
    with open(path, "ab") as out:
        while (head := _read(source, RECORD.size)) is not None:
            fields = list(RECORD.unpack(head))
            raw = _read(source, fields[-1]) if fields[-1] else b""
            if raw is None:
                break  # the mission died half-way through a record
            payload = zlib.compress(raw, LEVEL) if raw else b""
            fields[-1] = len(payload)
            out.write(RECORD.pack(*fields) + payload)
            if fields[1] == STEP_END:
                out.flush()


if __name__ == "__main__":
    try:
        sink(sys.argv[1])
    except OSError as exc:  # a full disk: the mission reports it (its summary says)
        print(f"belief_steps: {exc}", file=sys.stderr)
        sys.exit(1)
    # The file is closed: skip the interpreter's clean-up, which the mission's last
    # step (closing the run folder) would otherwise wait for.
    os._exit(0)
