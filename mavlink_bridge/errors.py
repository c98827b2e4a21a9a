"""Typed errors of the bridge: each names the URL or command and gives a hint."""

from __future__ import annotations

__all__ = [
    "ArrivalTimeout",
    "BackgroundTaskFailed",
    "BridgeError",
    "CommandRejected",
    "ConnectionTimeout",
    "FieldFrameUnknown",
    "LinkLost",
    "LinkOpenError",
    "LogError",
    "MissionUploadError",
    "NotReady",
    "TargetRefused",
]


class BridgeError(Exception):
    """Base of the bridge's errors; ``hint`` says what to try."""

    hint: str = ""


class ConnectionTimeout(BridgeError):
    """No autopilot heartbeat on ``url`` within ``waited_s`` seconds."""

    def __init__(self, url: str, waited_s: float, hint: str = "") -> None:
        self.url, self.waited_s = url, waited_s
        self.hint = hint or (
            "is the vehicle sending to this port? PX4 SITL instance i sends to UDP "
            "14540+i (udpin://127.0.0.1:14540), ArduPilot SITL listens on tcp:127.0.0.1:5760, "
            "QGroundControl takes 14550; `uavsense stub` sends to 14540"
        )
        super().__init__(f"{url}: no autopilot heartbeat within {waited_s:g} s ({self.hint})")


class CommandRejected(BridgeError):
    """A command was answered with something other than ACCEPTED."""

    def __init__(self, command: str, result: str, reason: str = "", hint: str = "") -> None:
        self.command, self.result, self.reason, self.hint = command, result, reason, hint
        text = f"{command} rejected: {result}"
        if reason:
            text += f" (vehicle says: {reason})"
        if hint:
            text += f"; {hint}"
        super().__init__(text)


class LinkLost(BridgeError):
    """The vehicle went silent on ``url`` for ``silent_s`` seconds mid-flight."""

    def __init__(self, url: str, silent_s: float, hint: str = "") -> None:
        self.url, self.silent_s = url, silent_s
        self.hint = hint or (
            "radio out of range, cable or SITL gone? the vehicle's own data-link failsafe "
            "(hold, then return to launch) takes over"
        )
        super().__init__(f"{url}: nothing heard for {silent_s:.1f} s ({self.hint})")


class NotReady(BridgeError):
    """The vehicle answered but was not ready to fly by the deadline."""

    def __init__(self, url: str, missing: list[str], waited_s: float) -> None:
        self.url, self.missing, self.waited_s = url, list(missing), waited_s
        self.hint = f"run `uavsense doctor {url}` to see everything the vehicle reports"
        super().__init__(
            f"{url}: not ready after {waited_s:g} s, still missing: {'; '.join(missing)} "
            f"({self.hint})"
        )


class ArrivalTimeout(BridgeError):
    """A goto did not arrive (within tolerance, settled) before its deadline."""

    def __init__(self, url: str, target: str, distance_m: float, waited_s: float) -> None:
        self.url, self.distance_m, self.waited_s = url, distance_m, waited_s
        self.hint = (
            "wind above the airframe's speed, a geofence or altitude limit, or a mode "
            "change by the pilot or a failsafe"
        )
        super().__init__(
            f"{url}: did not reach {target} within {waited_s:g} s, still {distance_m:.2f} m "
            f"away ({self.hint})"
        )


class MissionUploadError(BridgeError):
    """A mission, geofence or rally upload failed."""

    def __init__(self, url: str, what: str, reason: str) -> None:
        self.url, self.what, self.reason = url, what, reason
        self.hint = "check the item count and frames the autopilot supports"
        super().__init__(f"{url}: {what} upload failed: {reason} ({self.hint})")


class LinkOpenError(BridgeError):
    """The port itself cannot be opened (no such device, port in use, TCP refused)."""

    def __init__(self, url: str, error: OSError) -> None:
        self.url, self.error = url, error
        self.hint = (
            "is the serial device there and yours (dialout group)? is another program "
            "(QGroundControl, MAVProxy) holding the port? is SITL running?"
        )
        super().__init__(f"{url}: cannot open the port: {error} ({self.hint})")


class FieldFrameUnknown(BridgeError):
    """Field metres asked for before home (or the given anchor) and the vehicle's local
    origin are known."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.hint = "call wait_ready() first"
        super().__init__(f"{url}: no home or local origin yet; {self.hint}")


class BackgroundTaskFailed(BridgeError):
    """A stream the bridge keeps for the vehicle (heartbeats, setpoints, MAVSDK's
    telemetry) died; ``error`` is what it raised."""

    def __init__(self, url: str, error: BaseException) -> None:
        self.url, self.error = url, error
        self.hint = "a fault of the bridge or its backend; the mavlink_bridge log has it"
        super().__init__(f"{url}: a background task of the bridge failed: {error!r}")


class LogError(BridgeError):
    """A flight log that cannot be read (as far as it was read, ``reason`` says)."""

    def __init__(self, path: object, reason: str, hint: str = "") -> None:
        self.path, self.reason = path, reason
        self.hint = hint or (
            "uavsense reads .tlog (MAVLink telemetry), PX4 .ulg and ArduPilot DataFlash .bin"
        )
        super().__init__(f"{path}: {reason} ({self.hint})")


class TargetRefused(BridgeError):
    """A target outside the vehicle's flight area: refused before it was sent.
    ``source`` says what set the area."""

    def __init__(
        self, url: str, target_m: tuple[float, float, float], why: str, source: str
    ) -> None:
        self.url, self.target_m, self.why = url, target_m, why
        self.hint = f"nothing was sent; the area is {source}"
        n, e, u = target_m
        super().__init__(
            f"{url}: target north {n:.2f}, east {e:.2f}, up {u:.2f} m refused: {why} ({self.hint})"
        )
