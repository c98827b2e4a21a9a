"""Writing ``belief_steps.bin`` as a mission goes (the format: :mod:`missions.belief_steps`).

Each map's bytes are kept up to date by its metric refresh
(:meth:`~autonomy.belief.RunningMetrics.recorded_bytes`: in the same pass over each
changed box); the mission takes each changed box's byte changes straight into shared
memory (:class:`~missions.belief_ring.BeliefRing`), and a process of its own
(:mod:`missions._belief_sink`, standard library only) compresses and writes the
records on another core — a thread would hold up the decision loop on the GIL.
"""

from __future__ import annotations

import contextlib
import json
import os
import struct
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import zstandard

from autonomy import kernels
from autonomy.agent import Agent
from autonomy.boxes import Box, whole
from missions._belief_sink import HANDOVER
from missions.belief_ring import BeliefRing, shared_file
from missions.belief_steps import (
    MAGIC,
    NO_FOOTPRINT,
    STEP_END,
    TRUTH,
    VERSION,
    Footprint,
    quantise,
)

__all__ = ["BeliefStepsWriter"]

# The recording process runs without site: it is given where zstandard is.
_ZSTANDARD_FOLDER = str(Path(zstandard.__file__).parent.parent)

# Steps are handed to the writer process at least this often (or once the buffer of
# our end of the pipe is full: heads only, the cells go through the ring).
_BATCH_S = 0.01
_BATCH_BYTES = 1 << 16


def _footprint(agent: Agent) -> Footprint:
    obs = agent.last_observation
    if obs is None:
        return NO_FOOTPRINT
    return obs.rows.start, obs.rows.stop, obs.cols.start, obs.cols.stop


def _end(step: int) -> bytes:
    return HANDOVER.pack(step, STEP_END, 0, 0, 0, 0, *NO_FOOTPRINT, 0, 0)


class BeliefStepsWriter:
    """Writes ``belief_steps.bin`` as a mission goes.

    :meth:`step` takes the change of each byte of the changed boxes (one compiled
    pass where the kernels are built) into shared memory; the recording
    process compresses and writes them. Steps are handed over every :data:`_BATCH_S`
    seconds; a mission that crashes keeps every step handed over. :meth:`end` hands
    over the rest, :meth:`close` waits until everything is written. Should that
    process die (a full disk), the mission goes on unrecorded and :meth:`close` says
    what happened.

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
        path.write_bytes(_file_header(rows, cols, uavs))
        self.path = path
        self._shape = (rows, cols)
        self._error: str | None = None
        # What a reader holds (the truth in the last slot, uav -1): each record is the
        # change from it.
        self._previous = np.zeros((uavs + 1, rows, cols), np.uint8)
        self._ring_fd = shared_file()
        try:
            # Room for every map twice: a round of a team fusing whole maps never waits.
            self._ring = BeliefRing(self._ring_fd, 2 * (uavs + 1) * rows * cols)
            script = str(Path(__file__).with_name("_belief_sink.py"))
            args = (path, self._ring_fd, self._ring.size, _ZSTANDARD_FOLDER)
            self._sink = subprocess.Popen(
                [sys.executable, "-I", "-S", script, *map(str, args)],
                stdin=subprocess.PIPE,
                # Our end's buffer gathers the steps between hand-overs (a write a
                # step would wake the process, which then takes the decision loop's
                # core for a moment, every step).
                bufsize=_BATCH_BYTES,
                # Its own session: the Ctrl-C that stops the mission must not stop
                # the recording of its last steps.
                start_new_session=True,
                pass_fds=(self._ring_fd,),
            )
        except BaseException:
            os.close(self._ring_fd)
            raise
        self._record(-1, TRUTH, whole(self._shape), NO_FOOTPRINT, quantise(np.asarray(truth)))
        self._write(_end(-1))
        self._hand_over()

    def step(self, step: int, agents: Sequence[Agent]) -> None:
        """Record every agent's map after ``step``: whole at step 0, else the boxes
        changed since the step before (an empty box when none changed)."""
        empty: Box = (slice(0, 0), slice(0, 0))
        for agent in agents:
            changed = agent.metrics.take_changed()
            fp = _footprint(agent)
            quantised = agent.metrics.recorded_bytes()
            for box in ([whole(self._shape)] if step == 0 else changed) or [empty]:
                self._record(step, agent.uav_id, box, fp, quantised)
        self._write(_end(step))
        if time.monotonic() - self._sent_s >= _BATCH_S:
            self._hand_over()

    def end(self) -> None:
        """Hand over the rest and tell the recording process that no more steps come:
        it finishes the file while the caller does other work (the run folder's last
        files), then :meth:`close` waits for it."""
        self._hand_over()
        with contextlib.suppress(OSError):
            if self._sink.stdin is not None:
                self._sink.stdin.close()

    def close(self) -> str | None:
        """Wait until everything sent is written (after :meth:`end`, if not called
        yet); returns what went wrong (None if nothing did: every step is in the
        file)."""
        if self._sink.stdin is not None and not self._sink.stdin.closed:
            self.end()
        self._sink.wait()
        self._ring.close()
        os.close(self._ring_fd)
        if self._sink.returncode != 0 and self._error is None:
            self._error = f"its writer process exited with code {self._sink.returncode}"
        return None if self._error is None else f"{self.path}: incomplete: {self._error}"

    def _record(self, step: int, uav: int, box: Box, fp: Footprint, quantised: np.ndarray) -> None:
        """One box of a map (``quantised``: its bytes, whole): the change of its bytes
        into the ring, its head (with where that is) down the pipe. The record holds
        the smallest box of nonzero changes within ``box`` where that cuts a quarter of
        its cells: a footprint's bytes may not change at all, and the recording process
        then compresses less.
        (A team makes thousands of records a mission: this path is kept short.)"""
        if self._error is not None:
            return
        bounds = kernels.bounds(*box, self._shape)
        if bounds is None:  # a box with steps: none a mission makes; not recordable
            self._error = f"a changed box with steps, {box}, cannot be recorded"
            return
        r0, r1, c0, c1 = bounds
        n, start = (r1 - r0) * (c1 - c0), 0
        if n:
            try:
                start, room = self._ring.reserve(n, self._sink_waits)
            except OSError as exc:
                self._error = str(exc)
                return
            if kernels.byte_changes is not None and kernels.readable(quantised, np.uint8):
                r0, r1, c0, c1 = kernels.byte_changes(
                    quantised, self._previous[uav], room, self._shape[1], *bounds
                )
            else:
                r0, r1, c0, c1 = self._changes(uav, bounds, quantised, room)
            n = self._ring.use(start, (r1 - r0) * (c1 - c0))
        self._write(HANDOVER.pack(step, uav, r0, r1, c0, c1, *fp, n, start))

    def _changes(
        self, uav: int, bounds: tuple[int, int, int, int], quantised: np.ndarray, room: np.ndarray
    ) -> tuple[int, int, int, int]:
        """numpy's record of a box (``(r0, r1, c0, c1)``): the change of each byte of
        ``quantised`` from what a reader holds (modulo 256); the reader then holds the
        new bytes. Returns the smallest box within it holding every nonzero change,
        whose changes are then at the start of ``room``, row after row."""
        held = self._previous[uav]
        box = (slice(bounds[0], bounds[1]), slice(bounds[2], bounds[3]))
        q = quantised[box]
        changes = room.reshape(q.shape)
        np.subtract(q, held[box], out=changes)  # uint8: modulo 256
        held[box] = q
        return _tighten(changes, bounds[0], bounds[2])

    def _sink_waits(self) -> bool:
        """The ring is full: hand over what waits, so that the process gets on;
        whether it still runs."""
        self._hand_over()
        return self._error is None and self._sink.poll() is None

    def _write(self, data: bytes) -> None:
        if self._error is not None or self._sink.stdin is None:
            return
        try:
            self._sink.stdin.write(data)
        except OSError as exc:  # the process died (a full disk): the mission goes on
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


def _tighten(changes: np.ndarray, top: int, left: int) -> tuple[int, int, int, int]:
    """The smallest box ``(r0, r1, c0, c1)`` holding every nonzero change of
    ``changes`` (a box's, its top-left cell at ``(top, left)`` of the map), those
    changes moved to the start of the buffer of ``changes`` (C-contiguous), row after
    row; empty (at the top-left cell) if none is. Where the cut would keep more than
    three quarters of the cells, the whole box, unmoved: the move would cost the
    mission more than the recording process saves (kernels.byte_changes does the
    same)."""
    rows = np.flatnonzero(changes.any(axis=1))
    if not rows.size:
        return top, top, left, left
    cols = np.flatnonzero(changes[rows[0] : rows[-1] + 1].any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    if 4 * (r1 - r0) * (c1 - c0) > 3 * changes.size:
        return top, top + changes.shape[0], left, left + changes.shape[1]
    tight = changes[r0:r1, c0:c1].copy()
    changes.reshape(-1)[: tight.size] = tight.ravel()
    return top + r0, top + r1, left + c0, left + c1


def _file_header(rows: int, cols: int, uavs: int) -> bytes:
    header = json.dumps(
        {
            "version": VERSION,
            "cells": [rows, cols],
            "uavs": uavs,
            "encoding": "uint8 q = floor(256 p), 255 for p = 1; payload: a zstd frame "
            "of q - previous q (mod 256)",
        }
    ).encode()
    return MAGIC + struct.pack("<I", len(header)) + header
