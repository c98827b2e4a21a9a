"""A log's whole track as arrays: for plots, tests and quick looks at a flight.

(Replay streams records instead; a track holds the whole flight in memory.)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavlink_bridge.errors import LogError
from mavlink_bridge.logs import open_log
from mavlink_bridge.logs.records import VehicleSample

__all__ = ["Track", "read_track"]


@dataclass(frozen=True, eq=False)
class Track:
    """One vehicle's samples, column by column.

    Attributes
    ----------
    system : int
    format : str
        The log's format.
    time_s, lat_deg, lon_deg, alt_amsl_m, alt_rel_m, speed_m_s : ndarray, shape (n,)
        NaN where a sample lacks the value.
    armed : ndarray of bool, shape (n,)
        False where unknown.
    modes : list of str or None
    """

    system: int
    format: str
    time_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_amsl_m: np.ndarray
    alt_rel_m: np.ndarray
    speed_m_s: np.ndarray
    armed: np.ndarray
    modes: list[str | None]

    def __len__(self) -> int:
        return int(self.time_s.size)


def read_track(path: str | Path, *, system: int | None = None) -> Track:
    """The samples of one vehicle of the log at ``path``.

    Raises
    ------
    LogError
        Not a log, or no position in it.
    """
    reader = open_log(path, system=system)
    samples = [r for r in reader.records() if isinstance(r, VehicleSample)]
    if not samples:
        raise LogError(path, "holds no position of the vehicle (no position messages)")
    cols = np.array(
        [(s.time_s, s.lat_deg, s.lon_deg, s.alt_amsl_m, s.alt_rel_m, s.speed_m_s) for s in samples],
        dtype=float,
    )
    t, lat, lon, amsl, rel, speed = cols.T
    armed = np.array([bool(s.armed) for s in samples])
    modes = [s.mode for s in samples]
    return Track(samples[0].system, reader.format, t, lat, lon, amsl, rel, speed, armed, modes)
