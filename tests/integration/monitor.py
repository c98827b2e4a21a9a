"""A second MAVLink client on a SITL vehicle: watches it, and can act as its pilot.

:class:`Monitor` connects with pymavlink to another port of the vehicle than the
flight's (ArduCopter: SERIAL1 or SERIAL2 over TCP; PX4: its GCS link's UDP port), says
it is a ground station (a heartbeat each second: PX4 sends to whoever spoke to it
first), asks for streams and records each change of mode or armed state from the
autopilot's heartbeats, in a thread of its own. As "the pilot" it can switch the
vehicle's mode by name (MAV_CMD_DO_SET_MODE, or the SET_MODE message if the command
gets no answer; the numbers are the bridge's own table, :mod:`mavlink_bridge.modes`),
and it can read the geofence back with the mission protocol (``mission_type`` FENCE:
MISSION_REQUEST_LIST → MISSION_COUNT → MISSION_REQUEST_INT → MISSION_ITEM_INT … →
MISSION_ACK).
"""

from __future__ import annotations

import os

# MAVLink 2 (mission_type is an extension field): before pymavlink's first import.
os.environ.setdefault("MAVLINK20", "1")

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil

from mavlink_bridge.modes import Flavour, mode_name, mode_request

__all__ = ["FenceItem", "Monitor", "MonitorError", "State"]

mav = mavutil.mavlink
_MISSION_MESSAGES = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK")


class MonitorError(RuntimeError):
    """The vehicle did not answer, or did not do what was waited for."""


@dataclass(frozen=True)
class State:
    """The vehicle's mode (its name and the heartbeat's ``custom_mode``) and armed
    state since ``time_s`` (``time.monotonic()``)."""

    time_s: float
    mode: str
    custom_mode: int
    armed: bool

    def __str__(self) -> str:
        return f"{self.mode} ({self.custom_mode}), {'armed' if self.armed else 'disarmed'}"


@dataclass(frozen=True)
class FenceItem:
    """One MISSION_ITEM_INT of the fence, as read back."""

    seq: int
    command: int
    frame: int
    param1: float
    lat_deg: float
    lon_deg: float


class Monitor:
    """A pymavlink client that records the vehicle's states.

    Parameters
    ----------
    url : str
        pymavlink's connection string: ``tcp:127.0.0.1:PORT`` for an ArduCopter
        SITL's SERIAL1 or SERIAL2 (SITL opens them when it boots: the connection is
        retried until ``timeout_s``), ``udpout:127.0.0.1:PORT`` for a PX4 SITL's GCS
        link.
    system_id : int
        The vehicle's system id: only its autopilot's heartbeats count.
    flavour : {"ardupilot", "px4"}
        How its modes are numbered.
    source_system : int
        The monitor's own system id (the flight uses its own).
    """

    def __init__(
        self,
        url: str,
        system_id: int,
        *,
        flavour: Flavour = "ardupilot",
        source_system: int = 250,
        timeout_s: float = 30.0,
        stream_hz: int = 4,
    ) -> None:
        self.url, self.system_id, self.flavour = url, system_id, flavour
        self.states: list[State] = []
        self.relative_alt_m: float | None = None
        self.error: Exception | None = None  # what ended the reading thread, if not close()
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._mission: queue.Queue[Any] = queue.Queue()
        self._acks: queue.Queue[Any] = queue.Queue()
        self._versions: queue.Queue[Any] = queue.Queue()
        self._stop = threading.Event()
        self.conn = self._connect(url, source_system, timeout_s)
        self._thread = threading.Thread(target=self._read, name=f"monitor:{url}", daemon=True)
        self._thread.start()
        try:
            self.wait_for(lambda s: True, timeout_s, "heartbeat")
        except BaseException:
            self.close()  # its socket too: nobody else will
            raise
        self.request_streams(stream_hz)

    @staticmethod
    def _connect(url: str, source_system: int, timeout_s: float) -> Any:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                return mavutil.mavlink_connection(
                    url,
                    source_system=source_system,
                    source_component=mav.MAV_COMP_ID_MISSIONPLANNER,
                    autoreconnect=False,
                    retries=0,
                )
            except OSError as exc:
                if time.monotonic() > deadline:
                    raise MonitorError(f"cannot connect to {url}: {exc}") from None
                time.sleep(0.2)

    # -- reading ---------------------------------------------------------------------

    def _read(self) -> None:
        beat = 0.0
        while not self._stop.is_set():
            try:
                if time.monotonic() > beat:
                    beat = time.monotonic() + 1.0
                    self._send("heartbeat", mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                               mav.MAV_STATE_ACTIVE)  # fmt: skip
                msg = self.conn.recv_match(blocking=True, timeout=0.2)
            except Exception as exc:
                if not self._stop.is_set():
                    self.error = exc
                return
            if msg is None or msg.get_srcSystem() != self.system_id:
                continue
            self._route(msg)

    def _route(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcComponent() == mav.MAV_COMP_ID_AUTOPILOT1:
            armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            with self._changed:
                last = self.states[-1] if self.states else None
                if last is None or (last.custom_mode, last.armed) != (msg.custom_mode, armed):
                    name = mode_name(self.flavour, msg.custom_mode)
                    self.states.append(State(time.monotonic(), name, msg.custom_mode, armed))
                    self._changed.notify_all()
        elif kind == "GLOBAL_POSITION_INT":
            self.relative_alt_m = msg.relative_alt / 1e3
        elif kind in _MISSION_MESSAGES and getattr(msg, "mission_type", 0) == (
            mav.MAV_MISSION_TYPE_FENCE
        ):
            self._mission.put(msg)
        elif kind == "COMMAND_ACK":
            self._acks.put(msg)
        elif kind == "AUTOPILOT_VERSION":
            self._versions.put(msg)

    @property
    def state(self) -> State | None:
        with self._lock:
            return self.states[-1] if self.states else None

    def history(self) -> str:
        """Every state recorded, one per line (for failure messages)."""
        with self._lock:
            return self._history()

    def wait_for(
        self, predicate: Callable[[State], bool], timeout_s: float, what: str, *, since: int = 0
    ) -> State:
        """The first state from index ``since`` on that satisfies ``predicate``,
        waiting up to ``timeout_s`` for it."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while True:
                for s in self.states[since:]:
                    if predicate(s):
                        return s
                left = deadline - time.monotonic()
                if left <= 0:
                    stopped = "" if self.error is None else f" (its reader stopped: {self.error!r})"
                    raise MonitorError(
                        f"{self.url}: no {what} within {timeout_s:.0f} s{stopped}; states "
                        "seen:\n" + (self._history() or "  (none)")
                    )
                self._changed.wait(min(left, 0.5))

    def _history(self) -> str:
        t0 = self.states[0].time_s if self.states else 0.0
        return "\n".join(f"  +{s.time_s - t0:6.1f} s  {s}" for s in self.states)

    def mark(self) -> int:
        """An index for ``wait_for(..., since=...)``: states from now on."""
        with self._lock:
            return len(self.states)

    def wait_mode(self, mode: str, timeout_s: float, *, since: int = 0) -> State:
        return self.wait_for(lambda s: s.mode == mode, timeout_s, f"mode {mode}", since=since)

    def wait_armed(self, armed: bool, timeout_s: float, *, since: int = 0) -> State:
        what = "arming" if armed else "disarm"
        return self.wait_for(lambda s: s.armed == armed, timeout_s, what, since=since)

    # -- acting ----------------------------------------------------------------------

    def _send(self, name: str, *args: Any) -> None:
        with self._send_lock:
            getattr(self.conn.mav, f"{name}_send")(*args)

    def request_streams(self, rate_hz: int) -> None:
        """Every data stream at ``rate_hz`` on this port (heartbeats come anyway)."""
        self._send(
            "request_data_stream", self.system_id, mav.MAV_COMP_ID_AUTOPILOT1,
            mav.MAV_DATA_STREAM_ALL, rate_hz, 1,
        )  # fmt: skip

    def command(self, command: int, *params: float, timeout_s: float = 3.0) -> int | None:
        """COMMAND_LONG; the MAV_RESULT of its COMMAND_ACK, None without one."""
        p = [*params, *[0.0] * (7 - len(params))]
        while not self._acks.empty():
            self._acks.get_nowait()
        deadline = time.monotonic() + timeout_s
        for confirmation in range(3):
            self._send("command_long", self.system_id, mav.MAV_COMP_ID_AUTOPILOT1, command,
                       confirmation, *p)  # fmt: skip
            while (left := min(deadline - time.monotonic(), timeout_s / 3)) > 0:
                try:
                    ack = self._acks.get(timeout=left)
                except queue.Empty:
                    break
                if ack.command == command:
                    return int(ack.result)
        return None

    def set_mode(self, mode: str, timeout_s: float = 10.0) -> State:
        """Switch the vehicle to mode ``mode`` (a name), as a pilot's GCS does:
        MAV_CMD_DO_SET_MODE, or SET_MODE if that gets no answer. Returns the first
        heartbeat state in that mode."""
        since = self.mark()
        state = self.state
        params, custom = mode_request(self.flavour, mode, state is not None and state.armed)
        result = self.command(mav.MAV_CMD_DO_SET_MODE, *params)
        if result is None:
            self._send("set_mode", self.system_id, int(params[0]), custom)
        elif result != mav.MAV_RESULT_ACCEPTED:
            raise MonitorError(f"{self.url}: DO_SET_MODE {mode} refused ({result})")
        return self.wait_mode(mode, timeout_s, since=since)

    def firmware_version(self, timeout_s: float = 5.0) -> str:
        """The autopilot's ``major.minor.patch`` from AUTOPILOT_VERSION."""
        while not self._versions.empty():
            self._versions.get_nowait()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.command(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1, timeout_s=1.0)
            try:
                msg = self._versions.get(timeout=1.0)
            except queue.Empty:
                continue
            v = msg.flight_sw_version
            return f"{v >> 24 & 0xFF}.{v >> 16 & 0xFF}.{v >> 8 & 0xFF}"
        raise MonitorError(f"{self.url}: no AUTOPILOT_VERSION within {timeout_s:.0f} s")

    def _mission_answer(self, send: Callable[[], None], kind: str, timeout_s: float) -> Any:
        """Send (and re-send each second) until a fence message of type ``kind``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            send()
            resend = time.monotonic() + 1.0
            while (left := min(resend, deadline) - time.monotonic()) > 0:
                try:
                    msg = self._mission.get(timeout=left)
                except queue.Empty:
                    break
                if msg.get_type() == kind:
                    return msg
        raise MonitorError(f"{self.url}: no fence {kind} within {timeout_s:.0f} s")

    def download_fence(self, timeout_s: float = 10.0) -> list[FenceItem]:
        """The vehicle's fence items, read with the mission protocol."""
        fence, system, comp = mav.MAV_MISSION_TYPE_FENCE, self.system_id, mav.MAV_COMP_ID_AUTOPILOT1
        while not self._mission.empty():
            self._mission.get_nowait()
        count = self._mission_answer(
            lambda: self._send("mission_request_list", system, comp, fence),
            "MISSION_COUNT", timeout_s,
        ).count  # fmt: skip
        items: list[FenceItem] = []
        for seq in range(count):
            while True:
                msg = self._mission_answer(
                    lambda s=seq: self._send("mission_request_int", system, comp, s, fence),
                    "MISSION_ITEM_INT", timeout_s,
                )  # fmt: skip
                if msg.seq == seq:
                    break
            items.append(
                FenceItem(msg.seq, msg.command, msg.frame, msg.param1, msg.x / 1e7, msg.y / 1e7)
            )
        self._send("mission_ack", system, comp, mav.MAV_MISSION_ACCEPTED, fence)
        return items

    def clear_fence(self, timeout_s: float = 10.0) -> None:
        """Remove the vehicle's fence (MISSION_CLEAR_ALL, mission_type FENCE)."""
        fence, system, comp = mav.MAV_MISSION_TYPE_FENCE, self.system_id, mav.MAV_COMP_ID_AUTOPILOT1
        while not self._mission.empty():
            self._mission.get_nowait()
        ack = self._mission_answer(
            lambda: self._send("mission_clear_all", system, comp, fence), "MISSION_ACK", timeout_s
        )
        if ack.type != mav.MAV_MISSION_ACCEPTED:
            raise MonitorError(f"{self.url}: fence not cleared (result {ack.type})")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.conn.close()

    def __enter__(self) -> Monitor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
