"""The field frame of one vehicle: home, its local origin, and poses in field metres.

Three geodetic points matter (docs/mavlink.md):

- the **anchor**, origin of the field frame: the mission's geodetic anchor (the
  field's south-west corner), or by default the vehicle's home. Field positions are
  ``(north_m, east_m, up_m)`` from it, ``up_m`` above the anchor's altitude (the
  field's ground);
- **home** (HOME_POSITION), which ``alt_rel_m`` is measured from;
- the **local origin** (GPS_GLOBAL_ORIGIN), which LOCAL_POSITION_NED and local
  position targets are relative to. It need not be home, and either may move.

:class:`FieldFrame` infers home and the origin from whatever the vehicle reported
(:meth:`FieldFrame.update`), converts field metres to the vehicle's local NED and
back, and turns a backend's :class:`Sample` into a :class:`VehiclePose`, once per
sample. It needs no link: a backend (or a test) hands it what it heard.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from mavlink_bridge.errors import FieldFrameUnknown
from mavlink_bridge.frames import Anchor
from mavlink_bridge.modes import Flavour

__all__ = ["HOME_WAIT_S", "FieldFrame", "FieldM", "NedM", "Sample", "VehiclePose"]

_log = logging.getLogger("mavlink_bridge.vehicle")
HOME_WAIT_S = 3.0
"""After the first position, how long to wait for HOME_POSITION and GPS_GLOBAL_ORIGIN
before taking them from the position instead."""
NedM = tuple[float, float, float]
"""``(north_m, east_m, down_m)`` in a local NED frame (the vehicle's, unless named)."""
FieldM = tuple[float, float, float]
"""``(north_m, east_m, up_m)`` in the field frame: from the anchor, up from its altitude."""


@dataclass(frozen=True)
class Sample:
    """What a backend last heard, in the vehicle's own terms.

    Attributes
    ----------
    time_s : float
        ``time.monotonic()`` when the position arrived.
    local_ned_m : (float, float, float) or None
        LOCAL_POSITION_NED (origin: the vehicle's local-frame origin).
    lat_deg, lon_deg, alt_amsl_m : float
        Global position (NaN before the first).
    yaw_deg : float
    speed_m_s : float
        Ground speed, 3-D.
    """

    time_s: float
    local_ned_m: NedM | None
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    yaw_deg: float
    speed_m_s: float


@dataclass(frozen=True)
class VehiclePose:
    """A snapshot of where the vehicle is.

    Attributes
    ----------
    time_s : float
        ``time.monotonic()`` of the telemetry sample.
    north_m, east_m, up_m : float
        Field frame: from the anchor (``up_m`` above the anchor's altitude).
    lat_deg, lon_deg, alt_amsl_m : float
    alt_rel_m : float
        Above home.
    yaw_deg, speed_m_s : float
    armed : bool
    mode : str
    """

    time_s: float
    north_m: float
    east_m: float
    up_m: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    alt_rel_m: float
    yaw_deg: float
    speed_m_s: float
    armed: bool
    mode: str


class FieldFrame:
    """Home, the local origin and the field frame of one vehicle.

    Parameters
    ----------
    url : str
        The vehicle's connection URL, to name it in errors and log lines.
    anchor : Anchor, optional
        Origin of the field frame; by default home, once known (:meth:`adopt_home`).
    say : callable, optional
        Takes the bridge's notes for the vehicle's STATUSTEXT history (what it
        assumed in place of a message that never came).
    clock : callable
        Seconds, monotonic (``time.monotonic``).

    Attributes
    ----------
    anchor, home, origin : Anchor or None
        None until known.
    """

    def __init__(
        self,
        url: str,
        *,
        anchor: Anchor | None = None,
        say: Callable[[str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.url = url
        self.anchor = anchor
        self.home: Anchor | None = None
        self.origin: Anchor | None = None
        self._say = say or (lambda text: None)
        self._clock = clock
        self._first_position_s: float | None = None
        self._origin_reported = False  # by GPS_GLOBAL_ORIGIN, which then prevails
        self._pose_key: tuple[object, ...] | None = None
        self._pose: VehiclePose | None = None

    # ---- home and origin from what the vehicle reported -------------------------------

    def position_seen(self) -> None:
        """A backend calls this at every position message: the wait for home and the
        origin counts from the first."""
        if self._first_position_s is None:
            self._first_position_s = self._clock()

    def update(
        self,
        *,
        flavour: Flavour,
        home: Anchor | None,
        home_local_ned_m: NedM | None,
        origin: Anchor | None,
        position: Anchor | None,
        local_ned_m: NedM | None,
        in_flight: bool = False,
    ) -> None:
        """Home and the local origin from the latest of each report (None: not heard).

        Home: HOME_POSITION; failing that for :data:`HOME_WAIT_S` after the first
        position, the current position (older firmware sends home only after arming).
        Origin: GPS_GLOBAL_ORIGIN, which prevails once heard; before it, on PX4, home
        moved back by home's local position (ArduPilot reports home's local position
        as zeros, which says nothing there); failing both for :data:`HOME_WAIT_S`, the
        global position moved back by the local one. Each fallback is noted with
        ``say``.

        Parameters
        ----------
        flavour : {"px4", "ardupilot"}
        home : Anchor or None
            HOME_POSITION's geodetic position.
        home_local_ned_m : (float, float, float) or None
            HOME_POSITION's local position (x, y, z).
        origin : Anchor or None
            GPS_GLOBAL_ORIGIN.
        position : Anchor or None
            The global position (GLOBAL_POSITION_INT).
        local_ned_m : (float, float, float) or None
            The local position (LOCAL_POSITION_NED).
        in_flight : bool
            Targets were sent: a moved origin is worth a warning then.
        """
        waited = (
            self._first_position_s is not None
            and self._clock() - self._first_position_s > HOME_WAIT_S
        )
        fallback = position if waited and local_ned_m is not None else None
        self._update_home(home, fallback)
        self._update_origin(flavour, home, home_local_ned_m, origin, in_flight)
        if self.origin is None and fallback is not None and local_ned_m is not None:
            n, e, d = local_ned_m
            self.origin = Anchor.received(*fallback.to_geodetic(-n, -e, d))
            if self.origin is not None:
                self._say("bridge: no GPS_GLOBAL_ORIGIN, local origin taken from the position")

    def _update_home(self, home: Anchor | None, fallback: Anchor | None) -> None:
        if home is not None:
            self.home = home
        elif self.home is None and fallback is not None:
            self.home = fallback
            self._say("bridge: no HOME_POSITION, home is the position at connect")

    def _update_origin(
        self,
        flavour: Flavour,
        home: Anchor | None,
        home_local_ned_m: NedM | None,
        origin: Anchor | None,
        in_flight: bool,
    ) -> None:
        if origin is not None:
            if self.origin not in (None, origin) and in_flight:
                _log.warning("%s: the local origin moved in flight to %s", self.url, origin)
                self._say("bridge: the vehicle's local origin moved; targets follow it")
            self.origin, self._origin_reported = origin, True
        elif not self._origin_reported and flavour == "px4" and home is not None:
            if home_local_ned_m is not None and all(map(math.isfinite, home_local_ned_m)):
                n, e, d = home_local_ned_m
                self.origin = Anchor.received(*home.to_geodetic(-n, -e, d))

    def missing(self) -> list[str]:
        """What is not known yet, as a readiness report lists it."""
        missing = []
        if self.home is None:
            missing.append("HOME_POSITION (asked with REQUEST_MESSAGE and GET_HOME_POSITION)")
        if self.origin is None:
            missing.append("GPS_GLOBAL_ORIGIN (the local frame's origin; asked for)")
        return missing

    def adopt_home(self) -> None:
        """Make home the anchor, unless the mission gave one."""
        if self.anchor is None:
            self.anchor = self.home

    # ---- conversions ---------------------------------------------------------------

    def field_anchor(self) -> Anchor:
        """The anchor, once it and the local origin are known.

        Raises
        ------
        FieldFrameUnknown
            Before that (``wait_ready()`` waits for them).
        """
        return self._anchor_and_origin()[0]

    def home_field_m(self) -> FieldM | None:
        """Home in the field frame, ``(north_m, east_m, up_m)`` from the anchor (None
        until both are known): where the vehicle takes off, and how high above the
        field's ground."""
        if self.home is None or self.anchor is None:
            return None
        h = self.home
        return self.anchor.to_local(h.lat_deg, h.lon_deg, h.alt_amsl_m)

    def _anchor_and_origin(self) -> tuple[Anchor, Anchor]:
        if self.anchor is None or self.origin is None:
            raise FieldFrameUnknown(self.url)
        return self.anchor, self.origin

    def field_to_local(self, north_m: float, east_m: float, up_m: float) -> NedM:
        """Field metres (from the anchor; ``up_m`` above it) → the vehicle's local NED.

        Raises
        ------
        FieldFrameUnknown
            Before the anchor and the origin are known.
        """
        anchor, origin = self._anchor_and_origin()
        if anchor == origin:
            return north_m, east_m, -up_m
        n, e, u = origin.to_local(*anchor.to_geodetic(north_m, east_m, up_m))
        return n, e, -u

    def local_to_field(self, north_m: float, east_m: float, down_m: float) -> FieldM:
        """The vehicle's local NED → field metres ``(north_m, east_m, up_m)``.

        Raises
        ------
        FieldFrameUnknown
            Before the anchor and the origin are known.
        """
        anchor, origin = self._anchor_and_origin()
        if anchor == origin:
            return north_m, east_m, -down_m
        return anchor.to_local(*origin.to_geodetic(north_m, east_m, -down_m))

    def pose(self, sample: Sample | None, *, armed: bool, mode: str) -> VehiclePose | None:
        """``sample`` as a field-frame snapshot (None without a sample, home or anchor).

        Waiters ask at every message the vehicle sends; the conversion (three pymap3d
        calls) is done once per sample and frame, and the same pose returned after.
        """
        if sample is None or self.home is None or self.anchor is None:
            return None
        key = (sample, self.origin, self.anchor, self.home, armed, mode)
        if key != self._pose_key:
            self._pose_key, self._pose = key, self._convert(sample, armed, mode)
        return self._pose

    def _convert(self, s: Sample, armed: bool, mode: str) -> VehiclePose:
        assert self.home is not None and self.anchor is not None
        if s.local_ned_m is not None and self.origin is not None:
            north, east, up = self.local_to_field(*s.local_ned_m)
            lat, lon, amsl = self.anchor.to_geodetic(north, east, up)
        else:
            lat, lon, amsl = s.lat_deg, s.lon_deg, s.alt_amsl_m
            north, east, up = self.anchor.to_local(lat, lon, amsl)
        return VehiclePose(
            s.time_s, north, east, up, lat, lon, amsl, amsl - self.home.alt_amsl_m,
            s.yaw_deg, s.speed_m_s, armed, mode,
        )  # fmt: skip
