"""``belief_steps.bin``: every UAV's belief map after every step, compactly
(docs/run-folder.md §13).

A mission changes only a box of each map per step (the footprint, the LBP window, the
news fused), so the file holds, per step and UAV, the boxes changed since the step
before, quantised to one byte a cell (``q = ⌊256 p⌋``: its level among 256 equal
intervals, 255 for p = 1), as the change of each
byte (modulo 256: most are 0, even in a box fused whole) and zlib-compressed; step 0
holds whole maps, and the ground truth comes first. A step ends with a marker record:
a reader following a live run sees only whole steps. :class:`BeliefStepsWriter` is
called by the run folder after every step; :class:`BeliefHistory` reads the file, also
while it grows, and gives the maps of any step.

Layout (little-endian): the magic ``UAVSBEL1``, a ``u32`` length and that many bytes of
JSON header (``cells``, ``uavs``, ``encoding``), then records of a fixed head
(:data:`RECORD`: step, uav, the box's rows and columns, the UAV's latest footprint,
the payload's length) and the payload. ``uav`` is −1 for the ground truth and −2 for
a step's end marker.
"""

from __future__ import annotations

import contextlib
import json
import struct
import subprocess
import sys
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

try:
    import fcntl
except ImportError:  # not on Windows
    fcntl = None  # type: ignore[assignment]

from autonomy.agent import Agent
from autonomy.boxes import Box, whole

__all__ = [
    "FILE_NAME",
    "MAGIC",
    "RECORD",
    "BeliefHistory",
    "BeliefStepsWriter",
    "Footprint",
    "quantise",
]

FILE_NAME = "belief_steps.bin"
MAGIC = b"UAVSBEL1"
# step, uav, box rows/cols (start, stop), footprint rows/cols (start, stop), payload bytes
RECORD = struct.Struct("<iiHHHHHHHHI")
TRUTH, STEP_END = -1, -2
_KEYFRAME_EVERY = 16  # steps between the whole-map copies a reader keeps

# Steps are handed to the writer process at least this often, or once this much waits.
_BATCH_S = 0.01
_BATCH_BYTES = 1 << 19
Buffer = bytes | memoryview

Footprint = tuple[int, int, int, int]  # row start, row stop, col start, col stop
_NO_FOOTPRINT: Footprint = (0, 0, 0, 0)


def quantise(belief: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The recorded byte of each cell, ``q = ⌊256 p⌋`` (255 for p = 1; p is then
    about ``(q + 0.5) / 256``).

    Parameters
    ----------
    belief : ndarray of float, values in [0, 1]
    out : ndarray of uint8, optional
        Where to write (``belief``'s shape).

    Returns
    -------
    ndarray of uint8, ``belief``'s shape
    """
    if out is None:
        out = np.empty(belief.shape, np.uint8)
    # One pass: the product is truncated into bytes as it is written. Beliefs stay
    # below 1 (BELIEF_EPS); a 1 (the ground truth) would come out as 256 -> 0, so
    # those cells are set apart.
    np.multiply(belief, 256.0, out=out, casting="unsafe")
    if belief.size and belief.max() >= 1.0:
        out[belief >= 1.0] = 255
    return out


def _footprint(agent: Agent) -> Footprint:
    obs = agent.last_observation
    if obs is None:
        return _NO_FOOTPRINT
    return obs.rows.start, obs.rows.stop, obs.cols.start, obs.cols.stop


def _widen_pipe(stream: IO[bytes] | None) -> None:
    """A pipe of 1 MiB where Linux allows it (64 KiB by default): a step of a team
    fusing whole maps then never waits for the writer."""
    set_size = getattr(fcntl, "F_SETPIPE_SZ", None) if fcntl is not None else None
    if stream is not None and set_size is not None:
        with contextlib.suppress(OSError):
            fcntl.fcntl(stream.fileno(), set_size, 1 << 20)


def _end(step: int) -> bytes:
    return RECORD.pack(step, STEP_END, 0, 0, 0, 0, *_NO_FOOTPRINT, 0)


class BeliefStepsWriter:
    """Writes ``belief_steps.bin`` as a mission goes.

    :meth:`step` quantises the changed boxes and takes each byte's change (about a
    nanosecond a cell); a process of its own (:mod:`missions._belief_sink`)
    compresses and writes them, on another core — a thread would hold up the
    decision loop on the GIL. Steps are handed over every :data:`_BATCH_S` seconds
    (or every :data:`_BATCH_BYTES`); a mission that crashes keeps every step handed
    over.
    :meth:`close` hands over the rest and waits until everything is written.

    Parameters
    ----------
    path : Path
    truth : ndarray, shape (rows, cols)
        The ground truth (recorded first).
    uavs : int
    """

    def __init__(self, path: Path, truth: np.ndarray, uavs: int) -> None:
        rows, cols = truth.shape
        if max(rows, cols) > 0xFFFF:
            raise ValueError(f"maps of {rows}x{cols} cells: at most 65535 a side are recorded")
        header = json.dumps(
            {
                "version": 1,
                "cells": [rows, cols],
                "uavs": uavs,
                "encoding": "uint8 q = floor(256 p), 255 for p = 1; payload: zlib of "
                "q - previous q (mod 256)",
            }
        ).encode()
        path.write_bytes(MAGIC + struct.pack("<I", len(header)) + header)
        self.path = path
        self._shape = (rows, cols)
        # What a reader holds (the truth in the last slot, uav -1): each record is the
        # change from it.
        self._previous = np.zeros((uavs + 1, rows, cols), np.uint8)
        # Work arrays the size of a map: fresh ones of a whole map would be new pages
        # from the kernel at every call.
        self._q = np.empty(rows * cols, np.uint8)
        self._change = np.empty(rows * cols, np.uint8)
        self._error: str | None = None
        # A session of its own: the Ctrl-C that stops the mission must not stop the
        # recording of its last steps. The pipe's buffer of ours gathers the steps
        # between hand-overs (a write a step would wake the writer, which then takes
        # the decision loop's core for a moment, every step).
        self._sink = subprocess.Popen(
            [sys.executable, "-I", str(Path(__file__).with_name("_belief_sink.py")), str(path)],
            stdin=subprocess.PIPE,
            bufsize=_BATCH_BYTES,
            start_new_session=True,
        )
        _widen_pipe(self._sink.stdin)
        self._record(-1, TRUTH, whole(self._shape), _NO_FOOTPRINT, truth)
        self._write(_end(-1))
        self._hand_over()

    def step(self, step: int, agents: Sequence[Agent]) -> None:
        """Record every agent's map after ``step``: whole at step 0, else the boxes
        changed since the step before (an empty box when none changed)."""
        empty: Box = (slice(0, 0), slice(0, 0))
        for agent in agents:
            changed = agent.metrics.take_changed()
            fp = _footprint(agent)
            for box in ([whole(self._shape)] if step == 0 else changed) or [empty]:
                self._record(step, agent.uav_id, box, fp, agent.mapper.belief[box])
        self._write(_end(step))
        if time.monotonic() - self._sent_s >= _BATCH_S:
            self._hand_over()

    def close(self) -> str | None:
        """Wait until everything sent is written; returns what went wrong (None if
        nothing did: every step is in the file)."""
        self._hand_over()
        stdin = self._sink.stdin
        if stdin is not None and not stdin.closed:
            with contextlib.suppress(OSError):
                stdin.close()
        if self._sink.wait() != 0 and self._error is None:
            self._error = f"its writer process exited with code {self._sink.returncode}"
        return None if self._error is None else f"{self.path}: incomplete: {self._error}"

    def _record(self, step: int, uav: int, box: Box, fp: Footprint, data: np.ndarray) -> None:
        """One box: its head, then its raw payload (the sink compresses the payload)."""
        n = data.size
        rows, cols = box
        self._write(RECORD.pack(step, uav, rows.start, rows.stop, cols.start, cols.stop, *fp, n))
        if n:
            q = quantise(data, self._q[:n].reshape(data.shape))
            held = self._previous[uav][box]
            change = self._change[:n].reshape(data.shape)
            np.subtract(q, held, out=change)  # uint8 arithmetic: modulo 256
            held[...] = q
            self._write(change.data)

    def _write(self, data: Buffer) -> None:
        if self._error is not None or self._sink.stdin is None:
            return
        try:
            self._sink.stdin.write(data)
        except OSError as exc:  # the writer died (a full disk): the mission goes on
            self._error = str(exc)

    def _hand_over(self) -> None:
        """Everything gathered into the pipe (a crash of ours then loses none of it)."""
        self._sent_s = time.monotonic()
        if self._error is not None or self._sink.stdin is None:
            return
        try:
            self._sink.stdin.flush()
        except OSError as exc:
            self._error = str(exc)


@dataclass(frozen=True)
class _Record:
    step: int
    uav: int
    box: Footprint
    offset: int
    nbytes: int


class BeliefHistory:
    """Reads ``belief_steps.bin``, also while a run is writing it.

    Parameters
    ----------
    path : Path

    Attributes
    ----------
    shape : tuple of int
        ``(rows, cols)`` of a map.
    uavs : int
    truth : ndarray of uint8, shape (rows, cols)
        The ground truth, quantised.
    steps_done : int
        The last whole step read (−1 before step 0); :meth:`poll` reads more.
    footprints : list of list of tuple
        Per step, each UAV's latest footprint ``(row0, row1, col0, col1)`` (all 0
        before its first photo).

    Raises
    ------
    ValueError
        Not a belief-steps file, or its header is not whole yet.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: IO[bytes] = open(path, "rb")
        start = self._file.read(len(MAGIC) + 4)
        if len(start) < len(MAGIC) + 4 or start[: len(MAGIC)] != MAGIC:
            self._file.close()
            raise ValueError(f"{path}: not a belief-steps file (no {MAGIC.decode()} header)")
        (n,) = struct.unpack("<I", start[len(MAGIC) :])
        header = json.loads(self._file.read(n))
        self.shape: tuple[int, int] = (int(header["cells"][0]), int(header["cells"][1]))
        self.uavs = int(header["uavs"])
        self._offset = len(start) + n
        self.truth = np.zeros(self.shape, np.uint8)
        self._current = np.zeros((self.uavs, *self.shape), np.uint8)
        self._keyframes: dict[int, np.ndarray] = {}
        self._records: dict[int, list[_Record]] = {}
        self._pending: list[tuple[_Record, bytes]] = []
        self._pending_fp: list[Footprint] = [_NO_FOOTPRINT] * self.uavs
        self.footprints: list[list[Footprint]] = []
        self.steps_done = -1
        self.poll()

    def close(self) -> None:
        self._file.close()

    def poll(self) -> int:
        """Read what was written since the last call; returns :attr:`steps_done`."""
        self._file.seek(self._offset)
        data = self._file.read()
        pos = 0
        while len(data) - pos >= RECORD.size:
            fields = RECORD.unpack_from(data, pos)
            nbytes = fields[-1]
            if len(data) - pos - RECORD.size < nbytes:
                break  # the writer is half-way through this record
            start = pos + RECORD.size
            rec = _Record(fields[0], fields[1], fields[2:6], self._offset + start, nbytes)
            self._take(rec, fields[6:10], data[start : start + nbytes])
            pos += RECORD.size + nbytes
        self._offset += pos
        return self.steps_done

    def _take(self, rec: _Record, fp: tuple[int, ...], payload: bytes) -> None:
        if rec.uav == TRUTH:
            self._apply(self.truth, rec.box, payload)
        elif rec.uav == STEP_END and rec.step >= 0:  # (step −1 ends the truth)
            # A step's boxes are applied only once it is whole: the maps a reader
            # shows are always those of a step.
            for r, cells in self._pending:
                self._apply(self._current[r.uav], r.box, cells)
            self._records[rec.step] = [r for r, _ in self._pending]
            self.footprints.append(list(self._pending_fp))
            self._pending = []
            self.steps_done = rec.step
            if rec.step % _KEYFRAME_EVERY == 0:
                self._keyframes[rec.step] = self._current.copy()
        elif 0 <= rec.uav < self.uavs:
            self._pending.append((rec, payload))
            self._pending_fp[rec.uav] = (fp[0], fp[1], fp[2], fp[3])

    @staticmethod
    def _apply(target: np.ndarray, box: Footprint, payload: bytes) -> None:
        r0, r1, c0, c1 = box
        if r1 > r0 and c1 > c0:
            change = np.frombuffer(zlib.decompress(payload), np.uint8)
            target[r0:r1, c0:c1] += change.reshape(r1 - r0, c1 - c0)  # modulo 256

    def beliefs_at(self, step: int) -> np.ndarray:
        """Every UAV's quantised map after ``step``: uint8, shape (uavs, rows, cols).

        Raises
        ------
        IndexError
            For a step not recorded (yet).
        """
        if not 0 <= step <= self.steps_done:
            raise IndexError(f"step {step}: the recording has steps 0 … {self.steps_done}")
        if step == self.steps_done:
            return self._current.copy()
        base = step - step % _KEYFRAME_EVERY
        maps = self._keyframes[base].copy()
        for s in range(base + 1, step + 1):
            for rec in self._records[s]:
                self._file.seek(rec.offset)
                self._apply(maps[rec.uav], rec.box, self._file.read(rec.nbytes))
        return maps
