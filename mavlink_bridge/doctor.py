"""``uavsense doctor``: what a vehicle on a link says about itself, and what is missing.

The answer to "it waits forever": every system/component heard, the autopilot family
and mode, home, GPS, battery and position — and, for each thing a client waits for
that never came, what it is and why it may be missing (docs/mavlink.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from mavlink_bridge.dialect import Connection, Message, mav, mavlink2_connection
from mavlink_bridge.errors import ConnectionTimeout, LinkOpenError
from mavlink_bridge.frames import parse_url
from mavlink_bridge.link import GCS_COMPONENT, GCS_SYSTEM
from mavlink_bridge.modes import flavour_of, mode_name

__all__ = ["Component", "Diagnosis", "diagnose"]


@dataclass(frozen=True)
class Component:
    """One MAVLink component heard on the link."""

    system: int
    component: int
    type: int
    autopilot: int


@dataclass(frozen=True)
class Diagnosis:
    """What the autopilot on a link reported while we listened.

    Attributes
    ----------
    url : str
    heard : tuple of Component
        Every system and component whose heartbeat came.
    system : int
        The autopilot's system id.
    flavour, mode : str
    armed : bool
    home : (lat_deg, lon_deg, alt_amsl_m) or None
        HOME_POSITION.
    gps_fix_type, satellites : int or None
        GPS_RAW_INT.
    battery_percent : int or None
        SYS_STATUS (None when the vehicle does not know).
    position : (lat_deg, lon_deg, alt_rel_m) or None
        GLOBAL_POSITION_INT, ``alt_rel_m`` above home.
    missing : tuple of str
        What a client waits for that never came, and why it may be missing.
    """

    url: str
    heard: tuple[Component, ...]
    system: int
    flavour: str
    mode: str
    armed: bool
    home: tuple[float, float, float] | None
    gps_fix_type: int | None
    satellites: int | None
    battery_percent: int | None
    position: tuple[float, float, float] | None
    missing: tuple[str, ...]

    def lines(self) -> list[str]:
        """A human-readable report, one fact per line."""
        out = [f"link {self.url}"]
        out += [
            f"  heard system {c.system} component {c.component} (type {c.type}, "
            f"autopilot {c.autopilot})"
            for c in self.heard
        ]
        out.append(
            f"autopilot: system {self.system}, {self.flavour}, mode {self.mode}, "
            f"{'armed' if self.armed else 'disarmed'}"
        )
        out.append(
            "home: "
            + ("none" if self.home is None else "{:.7f}, {:.7f}, {:.1f} m AMSL".format(*self.home))
        )
        out.append(f"gps: fix type {self.gps_fix_type}, {self.satellites} satellites")
        out.append(f"battery: {self.battery_percent} %")
        out.append(
            "position: "
            + (
                "none"
                if self.position is None
                else "{:.7f}, {:.7f}, {:.1f} m above home".format(*self.position)
            )
        )
        out += [f"MISSING: {m}" for m in self.missing] or ["nothing missing"]
        return out


def _request(link: Connection, system: int, msg_id: int) -> None:
    link.mav.command_long_send(system, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, msg_id, 0, 0, 0, 0, 0, 0)


def diagnose(url: str, *, listen_s: float = 3.0, timeout_s: float = 10.0) -> Diagnosis:
    """Listen on ``url``, ask the first autopilot for home and its version, report.

    Raises
    ------
    ConnectionTimeout
        No heartbeat from an autopilot (component 1) within ``timeout_s``.
    LinkOpenError
        The port cannot be opened (no such device, in use, TCP refused).
    """
    parsed = parse_url(url)
    try:
        link = mavlink2_connection(
            parsed.pymavlink,
            source_system=GCS_SYSTEM,
            source_component=GCS_COMPONENT,
            **parsed.pymavlink_kwargs(),
        )
    except OSError as exc:
        raise LinkOpenError(url, exc) from exc
    try:
        return _listen(link, url, listen_s, timeout_s)
    finally:
        link.close()


def _listen(link: Connection, url: str, listen_s: float, timeout_s: float) -> Diagnosis:
    heard: dict[tuple[int, int], Component] = {}
    latest: dict[str, Message] = {}
    autopilot: Component | None = None
    start = time.monotonic()
    end = start + timeout_s
    next_heartbeat = 0.0
    while time.monotonic() < end:
        now = time.monotonic()
        if now >= next_heartbeat:  # a ground station's 1 Hz heartbeat
            link.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            next_heartbeat = now + 1.0
        msg = link.recv_match(blocking=True, timeout=0.1)
        if msg is None or msg.get_type() == "BAD_DATA":
            continue
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.get_type() == "HEARTBEAT":
            heard[src] = Component(*src, msg.type, msg.autopilot)
            if autopilot is None and src[1] == 1 and msg.autopilot != mav.MAV_AUTOPILOT_INVALID:
                autopilot = heard[src]
                end = time.monotonic() + listen_s
                _request(link, src[0], mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
                _request(link, src[0], mav.MAVLINK_MSG_ID_HOME_POSITION)
                # Older firmware knows only GET_HOME_POSITION (docs/mavlink.md).
                link.mav.command_long_send(
                    src[0], 1, mav.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0
                )
        if autopilot is not None and src == (autopilot.system, 1):
            latest[msg.get_type()] = msg
    if autopilot is None:
        raise ConnectionTimeout(url, timeout_s)
    return _report(url, tuple(heard.values()), autopilot, latest)


def _report(
    url: str, heard: tuple[Component, ...], ap: Component, latest: dict[str, Message]
) -> Diagnosis:
    hb = latest.get("HEARTBEAT")
    home = latest.get("HOME_POSITION")
    gps = latest.get("GPS_RAW_INT")
    sys_status = latest.get("SYS_STATUS")
    pos = latest.get("GLOBAL_POSITION_INT")
    missing = []
    if home is None:
        missing.append(
            "HOME_POSITION: asked for twice; older firmware sends home only "
            "after arming, so a bridge takes the first good position instead"
        )
    if gps is None:
        missing.append("GPS_RAW_INT: no GPS report (is the GPS connected and streamed?)")
    elif gps.fix_type < mav.GPS_FIX_TYPE_3D_FIX:
        missing.append(
            f"a 3-D GPS fix (fix type {gps.fix_type}, {gps.satellites_visible} "
            "satellites): wait outdoors with a clear sky"
        )
    if pos is None:
        missing.append("GLOBAL_POSITION_INT: no position estimate yet (estimator not ready)")
    if sys_status is None:
        missing.append("SYS_STATUS: no health or battery report")
    battery = (
        None
        if sys_status is None or sys_status.battery_remaining < 0
        else int(sys_status.battery_remaining)
    )
    return Diagnosis(
        url=url,
        heard=heard,
        system=ap.system,
        flavour=flavour_of(ap.autopilot),
        mode=mode_name(flavour_of(ap.autopilot), hb.custom_mode) if hb else "UNKNOWN",
        armed=bool(hb and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED),
        home=None
        if home is None
        else (home.latitude / 1e7, home.longitude / 1e7, home.altitude / 1e3),
        gps_fix_type=None if gps is None else gps.fix_type,
        satellites=None if gps is None else gps.satellites_visible,
        battery_percent=battery,
        position=None if pos is None else (pos.lat / 1e7, pos.lon / 1e7, pos.relative_alt / 1e3),
        missing=tuple(missing),
    )
