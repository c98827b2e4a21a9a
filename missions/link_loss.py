"""Link loss in flight: which UAVs fly our targets, which are lost, and every gap.

A vehicle silent for ``vehicle.link_timeout_s`` is lost. What then is
``vehicle.on_link_loss``, per UAV:

``"wait"`` (default)
    The team carries on and the lost UAV's turns are skipped (no photo, no move, no
    news). When it is heard again (a heartbeat and a position newer than the loss), the
    fleet checks its mode, arming and position: still flying our targets, or only
    holding, it is taken back into the guided mode where it is and rejoins at the next
    round, planning from the lattice pose nearest to where it actually is. Sent home or
    landing by its own failsafe it is left alone unless
    ``vehicle.resume_after_failsafe``; disarmed or in any other mode (the pilot's) it
    is left alone.
``"abort_uav"``
    The UAV leaves the mission; the others go on. Once heard again it is sent to
    ``vehicle.on_abort``.
``"abort"``
    The mission aborts, every vehicle to ``vehicle.on_abort``.

:class:`LinkWatch` keeps each UAV's :class:`Status` and one :class:`Gap` per loss,
which ``summary.json`` (``flight.gaps``) and ``flight.csv`` (rows ``link_lost`` and
``link_back``) record.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the mission file's checks import this module: keep it light
    from mavlink_bridge.field_frame import VehiclePose

__all__ = ["LINK_LOSS_POLICIES", "Gap", "LinkWatch", "Status"]

LINK_LOSS_POLICIES = ("wait", "abort_uav", "abort")


class Status(Enum):
    FLYING = "flying"  # flies our targets and takes its turns
    LOST = "lost"  # silent; may come back (on_link_loss = "wait")
    BACK = "back"  # heard again and taken back: rejoins at the next round
    DROPPED = "dropped"  # lost with on_link_loss = "abort_uav": never rejoins
    OUT = "out"  # left alone (a failsafe, the pilot, disarmed) or dropped and heard again


def _position(pose: VehiclePose | None) -> list[float] | None:
    return None if pose is None else [pose.north_m, pose.east_m, pose.up_m]


@dataclass
class Gap:
    """One loss of one UAV's link, from the moment it was lost.

    Attributes
    ----------
    uav : int
    step : int
        The mission step under way when it was lost.
    start_unix_s, start_monotonic_s : float
        When it was lost (``link_timeout_s`` after the vehicle last spoke).
    silent_s : float
        How long the vehicle had been silent then.
    mode_before : str
        The mode last heard before the loss.
    pose_before : VehiclePose or None
        The last telemetry pose before the loss.
    end_unix_s : float or None
        When it was heard again and judged (None: never).
    step_back : int or None
    mode_after : str or None
        The mode it came back in: what the vehicle did meanwhile.
    armed_after : bool or None
    pose_after : VehiclePose or None
    turns_skipped : int
    outcome : str
        What the fleet did about it, in words.
    """

    uav: int
    step: int
    start_unix_s: float
    start_monotonic_s: float
    silent_s: float
    mode_before: str
    pose_before: VehiclePose | None
    end_unix_s: float | None = None
    step_back: int | None = None
    mode_after: str | None = None
    armed_after: bool | None = None
    pose_after: VehiclePose | None = None
    turns_skipped: int = 0
    outcome: str = "still lost at the end of the flight"

    @property
    def duration_s(self) -> float | None:
        """Last heard before the loss → heard again (None while lost)."""
        if self.end_unix_s is None:
            return None
        return self.end_unix_s - self.start_unix_s + self.silent_s

    def as_dict(self) -> dict[str, Any]:
        """For ``summary.json``: times in Unix seconds, positions in field metres."""
        return {
            "uav": self.uav,
            "step_lost": self.step,
            "start_unix_s": self.start_unix_s,
            "end_unix_s": self.end_unix_s,
            "duration_s": self.duration_s,
            "silent_before_s": self.silent_s,
            "step_back": self.step_back,
            "mode_before": self.mode_before,
            "mode_after": self.mode_after,
            "armed_after": self.armed_after,
            "position_before_m": _position(self.pose_before),
            "position_after_m": _position(self.pose_after),
            "turns_skipped": self.turns_skipped,
            "outcome": self.outcome,
        }


class LinkWatch:
    """Each UAV's link status and the record of its gaps.

    Parameters
    ----------
    uavs : int
    policy : {"wait", "abort_uav", "abort"}
    clock : callable
        Unix seconds (``time.time``).

    Attributes
    ----------
    listeners : list of callable
        Each is called ``listener(gap, ended)`` when a gap opens (``ended`` False) and
        when it is judged (True).
    """

    def __init__(self, uavs: int, policy: str, clock: Callable[[], float] = time.time) -> None:
        if policy not in LINK_LOSS_POLICIES:
            raise ValueError(f"link loss policy must be one of {LINK_LOSS_POLICIES}: {policy!r}")
        self.policy = policy
        self.status = [Status.FLYING] * uavs
        self.gaps: list[Gap] = []
        self.step = 0  # the mission step under way, for the records
        self._open: dict[int, Gap] = {}
        self.listeners: list[Callable[[Gap, bool], None]] = []
        self._clock = clock

    def flying(self, uav: int) -> bool:
        """Whether UAV ``uav`` takes its turns now."""
        return self.status[uav] is Status.FLYING

    def gap(self, uav: int) -> Gap | None:
        """The open gap of ``uav`` (lost and not judged yet), if any."""
        return self._open.get(uav)

    def lost(self, uav: int, silent_s: float, mode: str, pose: VehiclePose | None) -> Gap | None:
        """UAV ``uav`` went silent: a new gap, unless it is already lost or out."""
        if self.status[uav] not in (Status.FLYING, Status.BACK):
            return None
        gap = Gap(uav, self.step, self._clock(), time.monotonic(), silent_s, mode, pose)
        self.gaps.append(gap)
        self._open[uav] = gap
        self.status[uav] = Status.DROPPED if self.policy == "abort_uav" else Status.LOST
        for listener in self.listeners:
            listener(gap, False)
        return gap

    def skipped(self, uav: int) -> None:
        """A turn of ``uav`` went by without it (counted in its last gap)."""
        for gap in reversed(self.gaps):
            if gap.uav == uav:
                gap.turns_skipped += 1
                return

    def judged(
        self,
        uav: int,
        *,
        mode: str,
        armed: bool,
        pose: VehiclePose | None,
        outcome: str,
        rejoins: bool,
    ) -> None:
        """UAV ``uav`` was heard again and dealt with: the gap closes; it rejoins at the
        next round (``rejoins``) or stays out of the mission."""
        gap = self._open.pop(uav)
        gap.end_unix_s, gap.step_back = self._clock(), self.step
        gap.mode_after, gap.armed_after, gap.pose_after = mode, armed, pose
        gap.outcome = outcome
        self.status[uav] = Status.BACK if rejoins else Status.OUT
        for listener in self.listeners:
            listener(gap, True)

    def rejoining(self) -> list[int]:
        """The UAVs taken back since the last round: they fly again from now on."""
        back = [i for i, s in enumerate(self.status) if s is Status.BACK]
        for i in back:
            self.status[i] = Status.FLYING
        return back

    def waiting_for_all(self) -> bool:
        """No UAV can take a turn and some may still come back: the mission waits."""
        if any(s in (Status.FLYING, Status.BACK) for s in self.status):
            return False
        return Status.LOST in self.status

    def none_left(self) -> bool:
        """No UAV flies, and none can come back: the mission cannot go on."""
        return all(s in (Status.OUT, Status.DROPPED) for s in self.status)

    def as_dicts(self) -> list[dict[str, Any]]:
        return [g.as_dict() for g in self.gaps]
