"""``belief_steps.bin``: every UAV's belief map after every step, compactly
(docs/run-folder.md §13).

A mission changes only a box of each map per step (the footprint, the LBP window, the
news fused), so the file holds, per step and UAV, the boxes changed since the step
before, quantised to one byte a cell (``q = ⌊256 p⌋``: its level among 256 equal
intervals, 255 for p = 1), as the change of each byte (modulo 256) and compressed
(a zstd frame; zlib in version 1 files, which are still read), each box cut to the
smallest one whose bytes changed (a map fused whole moves most cells by less than a
level); step 0 holds whole maps, and the ground truth comes first. A step ends with
a marker record: a reader following a live run sees only whole steps.
:class:`~missions.belief_writer.BeliefStepsWriter` is called by the run folder after
every step; :class:`BeliefHistory` reads the file, also while it grows, and gives the
maps of any step.

Layout (little-endian): the magic ``UAVSBEL1``, a ``u32`` length and that many bytes of
JSON header (``version``, ``cells``, ``uavs``, ``encoding``), then records of a fixed head
(:data:`RECORD`: step, uav, the box's rows and columns, the UAV's latest footprint,
the payload's length) and the payload. ``uav`` is −1 for the ground truth and −2 for
a step's end marker.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np
import zstandard

from autonomy.running_metrics import quantise_below_1

__all__ = [
    "FILE_NAME",
    "MAGIC",
    "NO_FOOTPRINT",
    "RECORD",
    "STEP_END",
    "TRUTH",
    "VERSION",
    "BeliefHistory",
    "Footprint",
    "quantise",
    "quantise_below_1",
]

FILE_NAME = "belief_steps.bin"
MAGIC = b"UAVSBEL1"
# step, uav, box rows/cols (start, stop), footprint rows/cols (start, stop), payload bytes
RECORD = struct.Struct("<iiHHHHHHHHI")
TRUTH, STEP_END = -1, -2
VERSION = 2
"""The version written: payloads are zstd frames (version 1: zlib streams)."""
# Each version's payload decompression, made for each reader: a zstd decompressor
# must not be used by two threads at once (a view serves one run to many pages).
_DECOMPRESS: dict[int, Callable[[], Callable[[bytes], bytes]]] = {
    1: lambda: zlib.decompress,
    2: lambda: zstandard.ZstdDecompressor().decompress,
}
_KEYFRAME_EVERY = 16  # steps between the whole-map copies a reader keeps

Footprint = tuple[int, int, int, int]  # row start, row stop, col start, col stop
NO_FOOTPRINT: Footprint = (0, 0, 0, 0)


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
    out = quantise_below_1(belief, out)
    # A 1 (the ground truth) comes out as 256 -> 0: those cells are set apart.
    if belief.size and belief.max() >= 1.0:
        out[belief >= 1.0] = 255
    return out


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
        version = header.get("version")
        if version not in _DECOMPRESS:
            self._file.close()
            raise ValueError(
                f"{path}: belief-steps version {version!r}, not one this uavsense reads "
                f"({', '.join(map(str, _DECOMPRESS))}): upgrade uavsense to view it"
            )
        self._decompress = _DECOMPRESS[version]()
        self.shape: tuple[int, int] = (int(header["cells"][0]), int(header["cells"][1]))
        self.uavs = int(header["uavs"])
        self._offset = len(start) + n
        self.truth = np.zeros(self.shape, np.uint8)
        self._current = np.zeros((self.uavs, *self.shape), np.uint8)
        self._keyframes: dict[int, np.ndarray] = {}
        self._records: dict[int, list[_Record]] = {}
        self._pending: list[tuple[_Record, bytes]] = []
        self._pending_fp: list[Footprint] = [NO_FOOTPRINT] * self.uavs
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

    def _apply(self, target: np.ndarray, box: Footprint, payload: bytes) -> None:
        r0, r1, c0, c1 = box
        if r1 > r0 and c1 > c0:
            change = np.frombuffer(self._decompress(payload), np.uint8)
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
