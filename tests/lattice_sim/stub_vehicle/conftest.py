"""Fixtures of the stub vehicle's tests: socket-free autopilots, messages off the wire,
and a pymavlink ground station for the end-to-end tests over loopback UDP."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from lattice_sim.stub_vehicle.autopilot import Autopilot
from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME, LocalFrame
from lattice_sim.stub_vehicle.missions import MissionItem
from lattice_sim.stub_vehicle.vehicle import StubVehicle
from mavlink_bridge.dialect import mav, mavlink2_connection
from mavlink_bridge.modes import PX4_MODES


class Sent(list):
    """What an autopilot sent, in order, with views for assertions."""

    def texts(self) -> list[str]:
        return [m.text for m in self if m.get_type() == "STATUSTEXT"]

    def of_type(self, kind: str) -> list[Any]:
        return [m for m in self if m.get_type() == kind]


@pytest.fixture
def recorder() -> type[Sent]:
    """The outbox class: ``recorder()`` is an empty list of sent messages with
    ``texts()`` and ``of_type(kind)``."""
    return Sent


@pytest.fixture
def make_autopilot() -> Callable[..., tuple[Autopilot, Sent, dict[int, list[Any]]]]:
    """``make_autopilot(flavour="px4", **config)``: ``(autopilot, outbox, mission
    lists)`` with no sockets; the lists are the mission protocol's (0 mission,
    1 geofence, 2 rally)."""

    def make(flavour: str = "px4", **config: Any) -> tuple[Autopilot, Sent, dict]:
        outbox = Sent()
        lists: dict[int, list[Any]] = {0: [], 1: [], 2: []}
        return Autopilot(StubConfig(flavour=flavour, **config), outbox.append, lists), outbox, lists

    return make


@pytest.fixture
def fly() -> Callable[..., None]:
    """``fly(autopilot, seconds, dt_s=0.05, until=None)``: advance vehicle time in
    steps, stopping early once ``until()`` holds; returns whether it did."""

    def run(ap: Autopilot, seconds: float, dt_s: float = 0.05, until=None) -> bool:
        for _ in range(round(seconds / dt_s)):
            ap.advance(dt_s)
            if until is not None and until():
                return True
        return until is None

    return run


@pytest.fixture
def airborne(make_autopilot, fly) -> Callable[..., tuple[Autopilot, Sent, dict[int, list[Any]]]]:
    """``airborne(flavour="px4", alt_m=10.0, **config)``: like ``make_autopilot``, but
    hovering ``alt_m`` above home after a completed take-off (nothing sent yet)."""

    def make(flavour: str = "px4", alt_m: float = 10.0, **config: Any) -> tuple:
        ap, sent, lists = make_autopilot(flavour, **config)
        assert ap.arm() == mav.MAV_RESULT_ACCEPTED
        if flavour == "ardupilot":
            assert ap.request_mode("GUIDED") == mav.MAV_RESULT_ACCEPTED
            assert ap.takeoff(alt_m) == mav.MAV_RESULT_ACCEPTED
        else:
            assert ap.takeoff(ap.frame.home.alt_amsl_m + alt_m) == mav.MAV_RESULT_ACCEPTED
        assert fly(ap, 30, until=lambda: "takeoff complete" in " ".join(sent.texts()))
        sent.clear()
        return ap, sent, lists

    return make


@pytest.fixture
def wire() -> Callable[..., Any]:
    """``wire(msg, system=255, component=190)``: ``msg`` as the stub receives it,
    packed by that sender and parsed back (so it has a source system and component)."""
    senders: dict[tuple[int, int], Any] = {}

    def through(msg: Any, system: int = 255, component: int = 190) -> Any:
        sender = senders.setdefault(
            (system, component), mav.MAVLink(None, srcSystem=system, srcComponent=component)
        )
        parsed = mav.MAVLink(None).parse_buffer(msg.pack(sender))
        assert parsed is not None and len(parsed) == 1
        return parsed[0]

    return through


# ---- a pymavlink ground station on loopback, for the vehicle's end-to-end tests ----

SPEEDUP = 10.0


class GroundStation:
    """A minimal pymavlink client: system 255, component 190, like MAVProxy."""

    def __init__(self, port: int) -> None:
        self.link = mavlink2_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.latest: dict[tuple[int, str], object] = {}
        self.send_heartbeats = True
        self.texts: list[str] = []

    def close(self) -> None:
        self.link.close()

    def pump(self, seconds: float, until=None, system: int = 1):
        """Read messages (keeping the latest per system and type) until ``until()``."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            msg = self.link.recv_match(blocking=True, timeout=0.05)
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.latest[(msg.get_srcSystem(), msg.get_type())] = msg
                if msg.get_type() == "STATUSTEXT":
                    self.texts.append(msg.text)
                if msg.get_type() == "HEARTBEAT" and self.send_heartbeats:
                    self.link.mav.heartbeat_send(
                        mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0
                    )
            if until is not None and until():
                return True
        return until is None

    def get(self, kind: str, system: int = 1):
        return self.latest.get((system, kind))

    def command(self, command: int, *params: float, system: int = 1, tries: int = 3) -> int:
        p = [*params, *([0.0] * (7 - len(params)))]
        for _ in range(tries):  # MAVSDK-like: 3 tries, 0.5 s each
            self.latest.pop((system, "COMMAND_ACK"), None)
            self.link.mav.command_long_send(system, 1, command, 0, *p)

            def acked():
                ack = self.get("COMMAND_ACK", system)
                return ack is not None and ack.command == command

            if self.pump(0.5, acked):
                ack = self.get("COMMAND_ACK", system)
                assert ack.target_system == 255 and ack.target_component == 190
                return ack.result
        raise TimeoutError(f"no COMMAND_ACK for command {command}")

    def mode(self, system: int = 1) -> str | None:
        hb = self.get("HEARTBEAT", system)
        if hb is None:
            return None
        code = ((hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF)
        return {v: k for k, v in PX4_MODES.items()}.get(code)

    def armed(self, system: int = 1) -> bool:
        hb = self.get("HEARTBEAT", system)
        return bool(hb and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)

    def rel_alt_m(self, system: int = 1) -> float:
        gp = self.get("GLOBAL_POSITION_INT", system)
        return math.nan if gp is None else gp.relative_alt / 1000.0

    def local(self, system: int = 1):
        lp = self.get("LOCAL_POSITION_NED", system)
        return None if lp is None else (lp.x, lp.y, lp.z)

    @staticmethod
    def deg_e7(north_m: float, east_m: float) -> tuple[int, int]:
        lat = 47.397742 + math.degrees(north_m / 6378137.0)
        lon = 8.545594 + math.degrees(east_m / (6378137.0 * math.cos(math.radians(47.397742))))
        return int(lat * 1e7), int(lon * 1e7)

    def upload(self, items: list[tuple], mission_type: int = 0) -> int:
        """The client side of a mission upload; returns the MISSION_ACK result."""
        self.latest.pop((1, "MISSION_ACK"), None)
        self.link.mav.mission_count_send(1, 1, len(items), mission_type)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            self.latest.pop((1, "MISSION_REQUEST_INT"), None)
            if self.pump(0.5, lambda: self.get("MISSION_REQUEST_INT") or self.get("MISSION_ACK")):
                ack = self.get("MISSION_ACK")
                if ack is not None:
                    return ack.type
                seq = self.get("MISSION_REQUEST_INT").seq
                frame, command, x, y, z = items[seq]
                self.link.mav.mission_item_int_send(
                    1, 1, seq, frame, command, 0, 1, 0, 0.5, 0, math.nan, x, y, z, mission_type
                )
        raise TimeoutError("mission upload did not finish")

    def download(self, mission_type: int = 0) -> list:
        """The client side of a mission download: the items."""
        self.latest.pop((1, "MISSION_COUNT"), None)
        self.link.mav.mission_request_list_send(1, 1, mission_type)
        assert self.pump(3, lambda: self.get("MISSION_COUNT"))
        items = []
        for seq in range(self.get("MISSION_COUNT").count):
            self.latest.pop((1, "MISSION_ITEM_INT"), None)
            self.link.mav.mission_request_int_send(1, 1, seq, mission_type)
            assert self.pump(3, lambda: self.get("MISSION_ITEM_INT"))
            items.append(self.get("MISSION_ITEM_INT"))
        self.link.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, mission_type)
        return items

    def take_off(self, rel_alt_m: float = 10.0) -> None:
        """Arm and take off (PX4), until it holds ``rel_alt_m`` above home."""
        self.pump(5, lambda: self.get("HEARTBEAT"))
        self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        self.command(mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 488.0 + rel_alt_m)
        assert self.pump(
            30, lambda: self.mode() == "HOLD" and abs(self.rel_alt_m() - rel_alt_m) < 0.3
        )


@pytest.fixture
def ground_station() -> type[GroundStation]:
    """``ground_station(port)``: a pymavlink ground station listening on ``port`` (the
    test closes it)."""
    return GroundStation


@pytest.fixture
def deg_e7() -> Callable[[float, float], tuple[int, int]]:
    """``deg_e7(north_m, east_m)``: latitude and longitude × 1e7 of a point near PX4
    SITL's home."""
    return GroundStation.deg_e7


@pytest.fixture
def stub_with() -> Callable[..., StubVehicle]:
    """``stub_with(port, **config)``: a started stub sending to ``port`` (the test
    stops it)."""

    def start(port: int, **cfg: Any) -> StubVehicle:
        return StubVehicle(StubConfig(connect=(f"udpout:127.0.0.1:{port}",), **cfg)).start()

    return start


@pytest.fixture
def stub_and_gcs(free_udp_port):
    """A started stub at 10x speed-up and a ground station on a fresh port."""
    port = free_udp_port()
    gcs = GroundStation(port)
    vehicle = StubVehicle(StubConfig(speedup=SPEEDUP, connect=(f"udpout:127.0.0.1:{port}",)))
    vehicle.start()
    try:
        yield vehicle, gcs
    finally:
        vehicle.stop()
        gcs.close()


def _mission_item(seq: int, n: float, e: float, rel_alt_m: float, command: int = 16) -> MissionItem:
    lat, lon, _ = LocalFrame(PX4_SITL_HOME).to_geodetic(np.array([n, e, 0.0]))
    return MissionItem(
        seq, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, 0, 1,
        0.0, 0.0, 0.0, math.nan, round(lat * 1e7), round(lon * 1e7), rel_alt_m,
    )  # fmt: skip


@pytest.fixture
def item() -> Callable[..., MissionItem]:
    """``item(seq, north_m, east_m, rel_alt_m, command=NAV_WAYPOINT)``: a mission item
    at a point of the stub's local frame (home at PX4 SITL's), altitude above home."""
    return _mission_item
