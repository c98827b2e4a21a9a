"""The stub vehicle: a kinematic multicopter behind MAVLink 2 over UDP, like PX4 SITL.

This module is the I/O loop: a thread that, every ``tick_s`` of wall time, receives
and dispatches what came in (:mod:`.dispatch`), repeats mission-protocol requests
(:mod:`.missions`), sends delayed packets (:mod:`.link`), advances the autopilot
(:mod:`.autopilot`) by the vehicle time that passed and streams the telemetry that is
due (:mod:`.telemetry`). Vehicle time runs ``speedup`` times faster than the wall
clock, vehicle timers included. ``docs/mavlink.md`` describes what the vehicle
speaks; :mod:`.flavours` the PX4 and ArduCopter differences; :mod:`.firmware` those of
ArduCopter 3.5 (``firmware="legacy"``: stream groups, :mod:`.streams`; the FENCE_POINT
geofence, :mod:`.legacy_fence`).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

from lattice_sim.stub_vehicle.autopilot import Autopilot
from lattice_sim.stub_vehicle.commands import Commands
from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.dispatch import Dispatcher
from lattice_sim.stub_vehicle.kinematics import Kinematics
from lattice_sim.stub_vehicle.legacy_fence import LegacyFence
from lattice_sim.stub_vehicle.link import FaultyLink
from lattice_sim.stub_vehicle.missions import MissionProtocol
from lattice_sim.stub_vehicle.params import ParamProtocol
from lattice_sim.stub_vehicle.streams import LegacyStreams
from lattice_sim.stub_vehicle.telemetry import Telemetry
from mavlink_bridge.dialect import Message, mav

__all__ = ["StubVehicle"]


class StubVehicle:
    """One simulated multicopter on its MAVLink links; run it with :meth:`start`.

    Use as a context manager (``with StubVehicle(cfg) as v: ...``) so that its thread
    and sockets are gone when the block ends.

    Parameters
    ----------
    config : StubConfig

    Attributes
    ----------
    config : StubConfig
    autopilot : Autopilot
        Modes, arming, failsafes, missions (no sockets).
    telemetry : Telemetry
    missions : MissionProtocol
        The mission, geofence and rally lists (``missions.lists``) and their transfers.
    link : FaultyLink
    streams : LegacyStreams or None
        The stream groups (legacy firmware only).
    legacy_fence : LegacyFence or None
        The FENCE_POINT store (legacy firmware only).
    """

    def __init__(self, config: StubConfig) -> None:
        self.config = config
        self.link = FaultyLink(
            config.endpoints, config.system_id, config.faults, config.signing_key
        )
        self._said_rejected_at = -float("inf")
        self.missions = MissionProtocol(
            self.link.encoder,
            self.link.send,
            self._mission_changed,
            typed=not config.legacy,
            retry_s=0.1 + 2.0 * config.faults.latency_s,  # an answer's round trip, and some
        )
        self.autopilot = Autopilot(config, self.link.send, self.missions.lists)
        self.telemetry = Telemetry(self.autopilot, self.link.send, self.link.gps_noise_m)
        self.streams: LegacyStreams | None = None
        self.legacy_fence: LegacyFence | None = None
        self._polls: list[Callable[[], None]] = [self.missions.poll]
        self._dispatch = Dispatcher(
            self.autopilot,
            Commands(self.autopilot, self.telemetry, config.do_set_mode, legacy=config.legacy),
            self.missions,
            ParamProtocol(self.autopilot, self.link.send),
            self.link.send,
            extra=self._legacy_handlers() if config.legacy else None,
            ack_set_mode=config.legacy,
        )
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _legacy_handlers(self) -> dict[str, Callable[[Message], object]]:
        """Set up the stream groups and the FENCE_POINT store; their messages' handlers.
        Both follow their parameters on every tick, however those were set."""
        self.streams = LegacyStreams(self.autopilot, self.telemetry)
        self.legacy_fence = LegacyFence(self.autopilot, self.link.send, self.missions.lists)
        self._polls += [self.streams.poll, self.legacy_fence.poll]
        return {
            "REQUEST_DATA_STREAM": self.streams.request,
            "FENCE_POINT": self.legacy_fence.store,
            "FENCE_FETCH_POINT": self.legacy_fence.fetch,
        }

    # ---- what tests and logs look at ----------------------------------------------------

    @property
    def kin(self) -> Kinematics:
        return self.autopilot.kin

    @property
    def mode(self) -> str:
        """The current mode as the flavour names it ("GUIDED", "BRAKE", "OFFBOARD")."""
        return self.autopilot.mode

    @property
    def armed(self) -> bool:
        return self.autopilot.armed

    @property
    def vehicle_time_s(self) -> float:
        return self.autopilot.time_s

    @property
    def statustexts(self) -> deque[str]:
        """The latest STATUSTEXTs sent."""
        return self.autopilot.statustexts

    @property
    def running(self) -> bool:
        """The I/O thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def cut_link(self, duration_s: float) -> None:
        """Drop every packet, both ways, for ``duration_s`` seconds of wall time."""
        self.link.cut(duration_s)

    # ---- life cycle ---------------------------------------------------------------------

    def start(self) -> StubVehicle:
        self._thread = threading.Thread(
            target=self._run, name=f"stub-vehicle-{self.config.system_id}", daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.link.close()

    def __enter__(self) -> StubVehicle:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            dt_s = (now - last) * self.config.speedup
            last = now
            self._tick(dt_s)
            self._stop.wait(self.config.tick_s)

    def _tick(self, dt_s: float) -> None:
        self._receive()
        for poll in self._polls:
            poll()
        self.link.flush()
        self.autopilot.advance(dt_s)
        self.telemetry.stream()

    def _receive(self) -> None:
        for msg in self.link.incoming():
            try:
                self._dispatch(msg)
            except (ValueError, OverflowError) as exc:  # odd values, not our own bugs
                text = f"Ignored bad {msg.get_type()}: {exc}"[:50]
                self.autopilot.say(text, mav.MAV_SEVERITY_WARNING)
        self._tell_rejected()

    def _tell_rejected(self) -> None:
        """Say what signing refused, at most once a wall second (a flood of unsigned
        packets must not become a flood of STATUSTEXTs)."""
        rejected = self.link.rejected
        if not rejected or time.monotonic() - self._said_rejected_at < 1.0:
            return
        more = f" (+{len(rejected) - 1})" if len(rejected) > 1 else ""
        self.autopilot.say(f"Rejected {rejected[-1]}{more}"[:50], mav.MAV_SEVERITY_WARNING)
        rejected.clear()
        self._said_rejected_at = time.monotonic()

    def _mission_changed(self, mission_type: int) -> None:
        self.autopilot.mission_changed(mission_type)
