"""Writing ``belief_steps.bin`` as a mission goes (the format: :mod:`missions.belief_steps`).

Each map's bytes are kept up to date by its metric refresh
(:meth:`~autonomy.running_metrics.RunningMetrics.recorded_bytes`: in the same pass over each
changed box); the mission copies each changed box's bytes into shared memory
(:class:`~missions.belief_ring.BeliefRing`), and a process of its own
(:mod:`missions._belief_sink`) takes their changes, compresses them and writes the
records on another core — a thread would hold up the decision loop on the GIL.
"""

from __future__ import annotations

import contextlib
import importlib.util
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

# The recording process runs without site: it is given where zstandard and numpy are
# (numpy is imported only where the kernel is not built), with numpy's threads kept
# to one.
_FOLDERS = os.pathsep.join(
    dict.fromkeys(str(Path(str(m.__file__)).parents[1]) for m in (zstandard, np))
)
_SINK_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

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

    :meth:`step` copies the bytes of the changed boxes into shared memory; the
    recording process takes their changes (one compiled pass a box where the kernels
    are built), compresses and writes them. Steps are handed over every :data:`_BATCH_S`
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
        self._ring_fd = shared_file()
        try:
            # Room for every map twice: a round of a team fusing whole maps never waits.
            self._ring = BeliefRing(self._ring_fd, 2 * (uavs + 1) * rows * cols)
            script = str(Path(__file__).with_name("_belief_sink.py"))
            args = (
                path,
                self._ring_fd,
                self._ring.size,
                rows,
                cols,
                uavs,
                _kernel_file(),
                _FOLDERS,
            )
            self._sink = subprocess.Popen(
                [sys.executable, "-I", "-S", script, *map(str, args)],
                stdin=subprocess.PIPE,
                env=os.environ | _SINK_ENV,
                # Our end's buffer gathers the steps between hand-overs (a write a
                # step would wake the process, which then takes the decision loop's
                # core for a moment, every step).
                bufsize=_BATCH_BYTES,
                # Its own session: the Ctrl-C that stops the mission must not stop
                # the recording of its last steps.
                start_new_session=True,
                pass_fds=(self._ring_fd,),
            )
            self._ring.map_ahead()
        except BaseException:
            os.close(self._ring_fd)
            raise
        self._records(-1, TRUTH, [whole(self._shape)], NO_FOOTPRINT, quantise(np.asarray(truth)))
        self._write(_end(-1))
        self._hand_over()

    def step(self, step: int, agents: Sequence[Agent]) -> None:
        """Record every agent's map after ``step``: whole at step 0, else the boxes
        changed since the step before (an empty box when none changed)."""
        empty: Box = (slice(0, 0), slice(0, 0))
        for agent in agents:
            changed = agent.metrics.take_changed()
            boxes = ([whole(self._shape)] if step == 0 else changed) or [empty]
            quantised = agent.metrics.recorded_bytes()
            self._records(step, agent.uav_id, boxes, _footprint(agent), quantised)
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

    def _records(
        self, step: int, uav: int, boxes: list[Box], fp: Footprint, quantised: np.ndarray
    ) -> None:
        """Boxes of a map (``quantised``: its bytes, whole): their bytes into the ring,
        their heads (with where they are) down the pipe, waiting for room where the
        recording process is behind; that process makes the records."""
        while self._error is None:
            try:
                heads, done = self._ring.fill(boxes, quantised, step, uav, fp)
                self._write(heads)
                if done == len(boxes):
                    return
                boxes = boxes[done:]
                self._ring.wait_for_room(self._sink_waits)  # hands the heads over
            except (OSError, ValueError) as exc:  # a box with steps; the process gone
                self._error = self._error or str(exc)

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


def _kernel_file() -> str:
    """The file of the compiled ``byte_changes``, for the recording process to load
    (empty where it is not built: numpy does the changes)."""
    spec = importlib.util.find_spec("autonomy._exact") if kernels.byte_changes else None
    return "" if spec is None or spec.origin is None else spec.origin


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
