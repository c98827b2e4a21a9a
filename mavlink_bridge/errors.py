"""Typed errors of the bridge: each names the URL or command and gives a hint."""

from __future__ import annotations

__all__ = ["BridgeError", "CommandRejected", "ConnectionTimeout"]


class BridgeError(Exception):
    """Base of the bridge's errors; ``hint`` says what to try."""

    hint: str = ""


class ConnectionTimeout(BridgeError):
    """No autopilot heartbeat on ``url`` within ``waited_s`` seconds."""

    def __init__(self, url: str, waited_s: float, hint: str = "") -> None:
        self.url, self.waited_s = url, waited_s
        self.hint = hint or (
            "is the vehicle sending to this port? PX4 SITL instance i sends to UDP "
            "14540+i (udpin://0.0.0.0:14540), ArduPilot SITL listens on tcp:127.0.0.1:5760, "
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
