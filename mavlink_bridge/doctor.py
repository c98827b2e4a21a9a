"""``uavsense doctor``: what a vehicle on a link says about itself, and what is missing.

The answer to "it waits forever": every system/component heard, the autopilot family,
firmware and mode, home, GPS, battery and position — and, for each thing a client
waits for that never came, what it is and why it may be missing (docs/mavlink.md).

Doctor asks the vehicle exactly as ``fly`` does (the same
:class:`~mavlink_bridge.capabilities.Negotiation`: version, streams with their
fallbacks, home), so what it reports is what a flight will get; it names every
request the firmware refused and the fallback taken. A vehicle that is still booting
(a SITL calibrates its barometer when its first client connects; an EKF takes tens of
seconds to use the GPS) is waited for, up to ``wait_s``, and while it is not ready the
report says why, in the vehicle's own words.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.modes import flavour_of
from mavlink_bridge.pymavlink_backend import PymavlinkVehicle

__all__ = ["Component", "Diagnosis", "diagnose"]

_POLL_S = 0.25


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
    firmware : str or None
        ``ArduCopter 4.0.7 (83158ed)``, from AUTOPILOT_VERSION.
    home : (lat_deg, lon_deg, alt_amsl_m) or None
        HOME_POSITION.
    gps_fix_type, satellites : int or None
        GPS_RAW_INT.
    battery_percent : int or None
        SYS_STATUS (None when the vehicle does not know).
    position : (lat_deg, lon_deg, alt_rel_m) or None
        GLOBAL_POSITION_INT, ``alt_rel_m`` above home.
    protocol_notes : tuple of str
        Requests the firmware refused and the fallbacks taken.
    said : tuple of str
        The vehicle's STATUSTEXT lines while we listened.
    waited_s : float
        From the heartbeat to the report.
    missing : tuple of str
        What a client waits for that never came, and why it may be missing.
    """

    url: str
    heard: tuple[Component, ...]
    system: int
    flavour: str
    mode: str
    armed: bool
    firmware: str | None
    home: tuple[float, float, float] | None
    gps_fix_type: int | None
    satellites: int | None
    battery_percent: int | None
    position: tuple[float, float, float] | None
    protocol_notes: tuple[str, ...]
    said: tuple[str, ...]
    waited_s: float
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
        out.append(f"firmware: {self.firmware or 'unknown (no AUTOPILOT_VERSION)'}")
        out += [f"protocol: {note}" for note in self.protocol_notes]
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
        if self.missing and self.said:
            out.append(f"vehicle says: {self.said[-1]}")
        out += [f"MISSING: {m}" for m in self.missing] or [
            f"nothing missing (ready after {self.waited_s:.1f} s)"
        ]
        return out


def diagnose(
    url: str,
    *,
    listen_s: float = 3.0,
    timeout_s: float = 10.0,
    wait_s: float = 30.0,
    progress: Callable[[list[str]], None] | None = None,
) -> Diagnosis:
    """Listen on ``url``, ask the first autopilot what ``fly`` would, and report.

    Parameters
    ----------
    url : str
    listen_s : float
        Listen at least this long after the heartbeat (for other components).
    timeout_s : float
        For the autopilot's heartbeat.
    wait_s : float
        After the heartbeat, wait up to this long for the vehicle to have everything
        (a booting vehicle); the report comes as soon as it has.
    progress : callable, optional
        Called with what is still missing each time that changes while waiting.

    Raises
    ------
    ConnectionTimeout
        No heartbeat from an autopilot (component 1) within ``timeout_s``.
    LinkOpenError
        The port cannot be opened (no such device, in use, TCP refused).
    """
    return asyncio.run(_diagnose(url, listen_s, timeout_s, max(wait_s, listen_s), progress))


async def _diagnose(
    url: str,
    listen_s: float,
    timeout_s: float,
    wait_s: float,
    progress: Callable[[list[str]], None] | None,
) -> Diagnosis:
    vehicle = PymavlinkVehicle(url, link_timeout_s=math.inf, telemetry_hz=2.0)
    heard: dict[tuple[int, int], Component] = {}
    vehicle.link.on_message(lambda msg: _hear(heard, msg))
    await vehicle.open(timeout_s)
    try:
        start = time.monotonic()
        shown: list[str] | None = None
        while True:
            missing = _missing(vehicle)
            elapsed = time.monotonic() - start
            if (elapsed >= listen_s and not missing) or elapsed >= wait_s:
                break
            said = _vehicle_said(vehicle)
            news = missing + ([f"vehicle says: {said[-1]!r}"] if said else [])
            if progress is not None and news != shown and elapsed >= listen_s:
                progress(news)
                shown = news
            await asyncio.sleep(_POLL_S)
        return _report(vehicle, tuple(heard.values()), missing, time.monotonic() - start)
    finally:
        await vehicle.close()


def _vehicle_said(v: PymavlinkVehicle) -> list[str]:
    """The vehicle's STATUSTEXT lines so far (not the bridge's own notes)."""
    return [t for t in v.texts_since(-math.inf) if not t.startswith("bridge:")]


def _hear(heard: dict[tuple[int, int], Component], msg: Message) -> None:
    if msg.get_type() == "HEARTBEAT":
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        heard[src] = Component(*src, msg.type, msg.autopilot)


def _missing(v: PymavlinkVehicle) -> list[str]:
    """What a client waits for, with why it may not have come."""
    v.ask_again()
    out = []
    if v.latest("HOME_POSITION") is None:
        out.append(
            "HOME_POSITION: asked for; older firmware sends home only after arming, so a "
            "bridge takes the first good position instead"
        )
    gps = v.latest("GPS_RAW_INT")
    if gps is None:
        out.append("GPS_RAW_INT: no GPS report (is the GPS connected?)" + _streams_hint(v))
    elif gps.fix_type < mav.GPS_FIX_TYPE_3D_FIX:
        out.append(
            f"a 3-D GPS fix (fix type {gps.fix_type}, {gps.satellites_visible} satellites): "
            "wait outdoors with a clear sky"
        )
    if v.latest("GLOBAL_POSITION_INT") is None:
        out.append(
            "GLOBAL_POSITION_INT: no position estimate yet (estimator not ready)" + _streams_hint(v)
        )
    if v.latest("SYS_STATUS") is None:
        out.append("SYS_STATUS: no health or battery report" + _streams_hint(v))
    return out + v.readiness_missing()


def _streams_hint(v: PymavlinkVehicle) -> str:
    if v.protocols.message_interval is False:
        return (
            "; the vehicle refused SET_MESSAGE_INTERVAL and was asked with "
            "REQUEST_DATA_STREAM: if nothing comes, set its SRn_ stream-rate parameters "
            "for this port (ArduPilot: SR0_POSITION, SR0_EXT_STAT, SR0_EXTRA1 > 0)"
        )
    return ""


def _report(
    v: PymavlinkVehicle, heard: tuple[Component, ...], missing: list[str], waited_s: float
) -> Diagnosis:
    hb, home = v.latest("HEARTBEAT"), v.latest("HOME_POSITION")
    gps, sys_status = v.latest("GPS_RAW_INT"), v.latest("SYS_STATUS")
    pos = v.latest("GLOBAL_POSITION_INT")
    battery = (
        None
        if sys_status is None or sys_status.battery_remaining < 0
        else int(sys_status.battery_remaining)
    )
    fw = v.protocols.firmware
    return Diagnosis(
        url=v.url,
        heard=heard,
        system=v.system_id,
        flavour=flavour_of(v.state.autopilot),
        mode=v.mode if hb is not None else "UNKNOWN",
        armed=v.armed,
        firmware=None if fw is None else fw.name,
        home=None
        if home is None
        else (home.latitude / 1e7, home.longitude / 1e7, home.altitude / 1e3),
        gps_fix_type=None if gps is None else gps.fix_type,
        satellites=None if gps is None else gps.satellites_visible,
        battery_percent=battery,
        position=None if pos is None else (pos.lat / 1e7, pos.lon / 1e7, pos.relative_alt / 1e3),
        protocol_notes=tuple(v.protocols.notes),
        said=tuple(_vehicle_said(v)),
        waited_s=waited_s,
        missing=tuple(missing),
    )
