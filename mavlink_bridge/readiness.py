"""The vehicle's own word on whether it may arm: pre-arm checks and the estimator.

An autopilot refuses to arm while its pre-arm checks fail (SYS_STATUS has a
MAV_SYS_STATUS_PREARM_CHECK sensor bit for them), and ArduPilot in a position mode
refuses until its EKF has an absolute position (EKF_STATUS_REPORT): ~30–40 s after
boot with a GPS. Waiting on those reports, rather than retrying arming against a
fixed deadline, lets the bridge wait exactly as long as the vehicle needs and say why
with the vehicle's words (its ``PreArm:`` lines). Only what the vehicle reports
counts: a vehicle that sends neither message is not held back.
"""

from __future__ import annotations

from dataclasses import dataclass

from mavlink_bridge.dialect import Message, mav

__all__ = ["Readiness", "prearm_text"]

_PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK
_EKF_POS_ABS = mav.EKF_POS_HORIZ_ABS
_EKF_CONST_POS = mav.EKF_CONST_POS_MODE
_PREARM_WORDS = ("prearm", "pre-arm", "preflight", "arming denied", "arm:")


def prearm_text(lines: list[str]) -> str:
    """The vehicle's latest pre-arm complaint among ``lines`` ("" if none)."""
    for line in reversed(lines):
        if line.lower().startswith(_PREARM_WORDS):
            return line
    return ""


@dataclass
class Readiness:
    """The latest SYS_STATUS pre-arm bit and EKF flags of one vehicle.

    Attributes
    ----------
    prearm_ok : bool or None
        The pre-arm-check bit healthy; None: the vehicle does not report it.
    ekf_flags : int or None
        EKF_STATUS_REPORT's flags; None: never sent.
    """

    prearm_ok: bool | None = None
    ekf_flags: int | None = None

    def hear(self, kind: str, msg: Message) -> None:
        """Take a SYS_STATUS or EKF_STATUS_REPORT into account (others are ignored)."""
        if kind == "SYS_STATUS":
            if msg.onboard_control_sensors_present & _PREARM:
                self.prearm_ok = bool(msg.onboard_control_sensors_health & _PREARM)
        elif kind == "EKF_STATUS_REPORT":
            self.ekf_flags = int(msg.flags)

    def missing(self, texts: list[str]) -> list[str]:
        """What the vehicle says stops it from arming; ``texts`` are its recent
        STATUSTEXT lines (quoted)."""
        out = []
        flags = self.ekf_flags
        if flags is not None and (not flags & _EKF_POS_ABS or flags & _EKF_CONST_POS):
            out.append(
                f"an absolute position from the EKF (EKF_STATUS_REPORT flags 0x{flags:x}): "
                "the estimator is not using the GPS yet (ArduPilot takes ~30-40 s after boot)"
            )
        if self.prearm_ok is False:
            said = prearm_text(texts)
            out.append(
                "its pre-arm checks to pass (SYS_STATUS)"
                + (f"; vehicle says: {said!r}" if said else "")
            )
        return out
