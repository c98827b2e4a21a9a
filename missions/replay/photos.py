"""Where a logged flight took its photos, by the rule the user picks (``--observe``).

- ``markers``: the photo markers ``uavsense fly`` writes into its ``.tlog``s, with the
  exact pose each photo was taken from (and its step and UAV);
- ``camera``: the autopilot's own camera triggers (CAMERA_FEEDBACK, CAMERA_TRIGGER and
  CAMERA_IMAGE_CAPTURED in a ``.tlog``; CAM / TRIG in a ``.bin``; ``camera_capture`` in a
  ``.ulg``), at the trigger's position or, without one, the latest sample's;
- ``hover[:SPEED_M_S[:DWELL_S]]``: the vehicle hovering — armed, above ``MIN_ALT_M``,
  not landing, slower than ``SPEED_M_S`` (0.3) for ``DWELL_S`` (0.5) — one photo per
  hover, at the sample where it has hovered that long. A hover ends when the vehicle
  has been faster for ``DWELL_S`` too (or lands): a speed estimate that crosses
  ``SPEED_M_S`` for a moment while the vehicle holds still (PX4's does) is not a
  new hover, and so not a second photo of the same place;
- ``every:SECONDS``: one photo every ``SECONDS`` of the log's positions (a replay
  leaves out those from less than a metre above the field's ground).

The rules run over the records as they stream past; nothing is interpolated: a photo's
pose is a logged sample's (or the trigger's own).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from mavlink_bridge.logs.records import CameraTrigger, LogRecord, PhotoMarker, VehicleSample
from missions.config import MissionError

__all__ = [
    "OBSERVE_RULES",
    "LoggedPhoto",
    "ObserveRule",
    "PhotoFinder",
    "find_photos",
    "parse_observe",
]

OBSERVE_RULES = ("markers", "camera", "hover", "every")
MIN_ALT_M = 1.0  # below this above home, a vehicle is on (or leaving) the ground
_NOT_SURVEYING = ("LAND", "PRECLAND", "DESCEND")


@dataclass(frozen=True)
class ObserveRule:
    """``--observe``: which rule, and its numbers."""

    kind: str
    speed_m_s: float = 0.3
    dwell_s: float = 0.5
    period_s: float = 0.0

    def describe(self) -> str:
        if self.kind == "hover":
            return f"hover (slower than {self.speed_m_s:g} m/s for {self.dwell_s:g} s)"
        if self.kind == "every":
            return f"every {self.period_s:g} s"
        return self.kind


def parse_observe(text: str) -> ObserveRule:
    """``markers``, ``camera``, ``hover[:SPEED_M_S[:DWELL_S]]`` or ``every:SECONDS``.

    Raises
    ------
    MissionError
        Naming what is allowed.
    """
    kind, *args = text.strip().split(":")
    allowed = "markers, camera, hover[:SPEED_M_S[:DWELL_S]] or every:SECONDS"
    try:
        numbers = [float(a) for a in args]
    except ValueError:
        raise MissionError(f"--observe {text!r}: the numbers must be numbers ({allowed})") from None
    if any(not (math.isfinite(n) and n > 0) for n in numbers):
        raise MissionError(f"--observe {text!r}: the numbers must be positive ({allowed})")
    if kind in ("markers", "camera") and not numbers:
        return ObserveRule(kind)
    if kind == "hover" and len(numbers) <= 2:
        return ObserveRule("hover", *numbers)
    if kind == "every" and len(numbers) == 1:
        return ObserveRule("every", period_s=numbers[0])
    raise MissionError(f"--observe {text!r}: must be one of {allowed}")


@dataclass(frozen=True)
class LoggedPhoto:
    """A photo the log says was taken.

    Attributes
    ----------
    time_s : float
    marker : PhotoMarker or None
        The exact pose, step and UAV (``markers`` rule).
    sample : VehicleSample or None
        The logged sample it was taken from (the other rules).
    trigger : CameraTrigger or None
        The autopilot's trigger, if that is what found it.
    """

    time_s: float
    marker: PhotoMarker | None = None
    sample: VehicleSample | None = None
    trigger: CameraTrigger | None = None


def _airborne(s: VehicleSample) -> bool:
    above = math.isfinite(s.alt_rel_m) and s.alt_rel_m > MIN_ALT_M
    return above and s.armed is not False and s.mode not in _NOT_SURVEYING


class PhotoFinder:
    """One rule's photos, found as the records stream past: :meth:`feed` each record,
    keep what it returns."""

    def __init__(self, rule: ObserveRule) -> None:
        self.rule = rule
        self._since: float | None = None  # hover: when the current slow run began
        self._taken = False  # hover: this hover has its photo
        self._fast_since: float | None = None  # hover: when the vehicle sped up
        self._due: float | None = None  # every: when the next photo is due
        self._latest: VehicleSample | None = None  # camera: the sample before a trigger

    def feed(self, r: LogRecord) -> LoggedPhoto | None:
        kind = self.rule.kind
        if kind == "markers":
            return LoggedPhoto(r.time_s, marker=r) if isinstance(r, PhotoMarker) else None
        if kind == "camera":
            return self._camera(r)
        if not isinstance(r, VehicleSample):
            return None
        return self._hover(r) if kind == "hover" else self._every(r)

    def _camera(self, r: LogRecord) -> LoggedPhoto | None:
        if isinstance(r, VehicleSample):
            self._latest = r
        elif isinstance(r, CameraTrigger):
            return LoggedPhoto(r.time_s, sample=self._latest, trigger=r)
        return None

    def _hover(self, r: VehicleSample) -> LoggedPhoto | None:
        if not _airborne(r):
            self._since, self._taken, self._fast_since = None, False, None
            return None
        if not r.speed_m_s <= self.rule.speed_m_s:  # NaN: not slow
            # The photo's dwell starts again; the hover (and its photo) ends only
            # once the vehicle has been faster for the dwell as well.
            self._since = None
            self._fast_since = r.time_s if self._fast_since is None else self._fast_since
            if r.time_s - self._fast_since >= self.rule.dwell_s:
                self._taken = False
            return None
        self._since = r.time_s if self._since is None else self._since
        self._fast_since = None
        if self._taken or r.time_s - self._since < self.rule.dwell_s:
            return None
        self._taken = True
        return LoggedPhoto(r.time_s, sample=r)

    def _every(self, r: VehicleSample) -> LoggedPhoto | None:
        has_position = r.has_global or r.local_ned_m is not None
        if not has_position or (self._due is not None and r.time_s < self._due):
            return None
        self._due = r.time_s + self.rule.period_s
        return LoggedPhoto(r.time_s, sample=r)


def find_photos(records: Iterable[LogRecord], rule: ObserveRule) -> Iterator[LoggedPhoto]:
    """The photos of a record stream, by ``rule``, in time order."""
    finder = PhotoFinder(rule)
    for r in records:
        photo = finder.feed(r)
        if photo is not None:
            yield photo
