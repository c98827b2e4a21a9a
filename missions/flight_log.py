"""``flight.csv`` and the flight's statistics: one row per photo of ``uavsense fly``,
and one per link event.

Columns (docs/run-folder.md): ``step, uav``, the target in the field frame, the
telemetry pose at arrival (field frame and geodetic), ``error_m`` (3-D), ``flight_s``
(target sent → arrived, wall seconds), ``overhead_ms`` (previous arrival → this target
sent: photo, map update, sharing and planning), then ``event`` (``photo``, or
``skipped``, ``link_lost``, ``link_back``), ``time_unix_s`` and ``note``. Rows wait for
:meth:`write`, which ``fly`` calls while the next vehicle flies, so that file output
never sits between an arrival and the next target.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mavlink_bridge.field_frame import VehiclePose
from missions.run_folder import Table

__all__ = ["EVENTS", "FLIGHT_COLUMNS", "FlightLog"]

FLIGHT_COLUMNS = (
    "step",
    "uav",
    "target_north_m",
    "target_east_m",
    "target_altitude_m",
    "north_m",
    "east_m",
    "altitude_m",
    "lat_deg",
    "lon_deg",
    "alt_amsl_m",
    "error_m",
    "flight_s",
    "overhead_ms",
    "event",
    "time_unix_s",
    "note",
)
EVENTS = ("photo", "skipped", "link_lost", "link_back")


def _describe(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.asarray(values)
    return {
        "mean": float(a.mean()),
        "p50": float(np.percentile(a, 50)),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
    }


def _pose_fields(pose: VehiclePose) -> tuple[str, ...]:
    return (
        repr(pose.north_m),
        repr(pose.east_m),
        repr(pose.up_m),
        f"{pose.lat_deg:.8f}",
        f"{pose.lon_deg:.8f}",
        f"{pose.alt_amsl_m:.3f}",
    )


@dataclass
class FlightLog:
    """Measured arrivals and bridge overheads of one flight.

    Attributes
    ----------
    last_arrival_s : float or None
        ``time.monotonic()`` of the telemetry sample that showed the last arrival.
    """

    table: Table
    last_arrival_s: float | None = None
    overheads_ms: list[float] = field(default_factory=list)
    flights_s: list[float] = field(default_factory=list)
    errors_m: list[float] = field(default_factory=list)
    _pending: list[tuple[object, ...]] = field(default_factory=list, init=False, repr=False)

    def target_sent(self, now_s: float) -> float | None:
        """A target went out at ``now_s``: the overhead since the last arrival (ms)."""
        if self.last_arrival_s is None:
            return None
        overhead = 1e3 * (now_s - self.last_arrival_s)
        self.overheads_ms.append(overhead)
        return overhead

    def arrived(
        self,
        step: int,
        uav: int,
        target: tuple[float, float, float],
        pose: VehiclePose,
        flight_s: float,
        overhead_ms: float | None,
    ) -> None:
        """Record an arrival (the row itself is written by :meth:`write`, later)."""
        self.last_arrival_s = pose.time_s
        err = math.dist(target, (pose.north_m, pose.east_m, pose.up_m))
        self.errors_m.append(err)
        self.flights_s.append(flight_s)
        self._pending.append(
            (
                step,
                uav,
                *(repr(float(v)) for v in target),
                *_pose_fields(pose),
                f"{err:.6f}",
                f"{flight_s:.4f}",
                "" if overhead_ms is None else f"{overhead_ms:.3f}",
                "photo",
                f"{time.time():.3f}",
                "",
            )
        )

    def event(
        self,
        step: int | None,
        uav: int,
        event: str,
        *,
        target: tuple[float, float, float] | None = None,
        pose: VehiclePose | None = None,
        note: str = "",
    ) -> None:
        """A row that is no photo: a turn ``skipped`` (with its target), a
        ``link_lost`` (with the last pose heard) or ``link_back`` (with the pose then)."""
        if event not in EVENTS[1:]:
            raise ValueError(f"flight.csv event must be one of {EVENTS[1:]}, got {event!r}")
        where = ("",) * 3 if target is None else tuple(repr(float(v)) for v in target)
        self._pending.append(
            (
                "" if step is None else step,
                uav,
                *where,
                *(_pose_fields(pose) if pose is not None else ("",) * 6),
                "",
                "",
                "",
                event,
                f"{time.time():.3f}",
                note,
            )
        )

    def write(self) -> None:
        """The recorded arrivals into ``flight.csv`` (flushed: a crash keeps them)."""
        if self._pending:
            self.table.write(self._pending)
            self._pending.clear()

    def stats(self) -> dict[str, Any]:
        return {
            "decisions": len(self.flights_s),
            "bridge_overhead_ms": _describe(self.overheads_ms),
            "flight_s": _describe(self.flights_s),
            "arrival_error_m": _describe(self.errors_m),
        }
