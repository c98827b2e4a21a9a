"""The vehicles of a flight: made, prepared, flown to their targets, watched, brought home.

A :class:`Fleet` holds one bridge :class:`~mavlink_bridge.vehicle.Vehicle` per UAV (and
the stub processes it started, if it flies stubs). :meth:`Fleet.prepare` takes one UAV
from connecting to hovering at its start pose: wait until ready, check that its home
is at the field, fence the field, arm, take off, switch to OFFBOARD / GUIDED.
:meth:`Fleet.watch` is a UAV's watchdog while the mission flies: it notices a lost
link, and a vehicle heard again (:mod:`missions.link_loss` says what happens then);
:meth:`Fleet.finish` sends every vehicle we still fly to RTL / land / hold.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from autonomy.lattice import Pose
from mavlink_bridge.connect import make_vehicle
from mavlink_bridge.errors import BridgeError, LinkLost
from mavlink_bridge.field_frame import VehiclePose
from mavlink_bridge.frames import Anchor
from mavlink_bridge.limits import TargetLimits
from mavlink_bridge.modes import HOLD_MODES
from mavlink_bridge.tasks import wait_for
from mavlink_bridge.vehicle import Vehicle
from missions.build import World
from missions.config import MissionError
from missions.link_loss import Gap, LinkWatch, Status
from missions.preflight import signing_key
from missions.stubs import StubProcess, start_stub

__all__ = ["Fleet"]

_ABORT_COMMAND_S = 5.0
_LANDING_S = 120.0  # vehicle seconds a return and landing may take
# A home farther than this from the field's centre (metres, or twice the field's
# size), or this much above or below its ground, means a wrong field.origin_*.
_HOME_OFF_M = 200.0
_HOME_UP_M = 20.0
# The modes an autopilot's own failsafe sends a vehicle to (PX4, ArduPilot).
_FAILSAFE_MODES = ("RTL", "LAND", "SMART_RTL")


class Fleet:
    """The mission's vehicles: stubs started here (if any), connections, flight.

    Parameters
    ----------
    world : World
    out_dir : Path
        The run folder (tlogs and stub logs go there).
    urls : list of str, optional
        One vehicle URL per UAV; None flies stubs started here.
    say : callable, optional
        Called with each line worth telling the user as it happens (a protocol
        fallback of a vehicle's firmware, a missing geofence).

    Attributes
    ----------
    warnings : list of str
        What ``say`` was told that lowers safety (no geofence), for the run folder.
    links : LinkWatch
        Which UAVs fly, which are lost, and every gap.
    """

    def __init__(
        self,
        world: World,
        out_dir: Path,
        urls: list[str] | None,
        say: Callable[[str], None] | None = None,
    ) -> None:
        self.world = world
        cfg = world.config
        self.v = cfg.vehicle
        f = cfg.field
        self.anchor = Anchor(f.origin_lat_deg, f.origin_lon_deg, f.origin_alt_amsl_m)
        self.stubs: list[StubProcess] = []
        self.vehicles: list[Vehicle] = []
        self.taken_over: dict[int, str] = {}  # UAV -> the mode it was switched to
        self.dropped: set[int] = set()  # left the mission after a link loss (abort_uav)
        # Stubs run faster than the wall clock: vehicle-time settings are scaled.
        self.time_scale = self.v.speedup if urls is None else 1.0
        self.urls = urls or []
        self.out_dir = out_dir
        self.say: Callable[[str], None] = say or (lambda _: None)
        self.warnings: list[str] = []
        self._notes_said: dict[int, int] = {}
        self.links = LinkWatch(len(world.team.agents), self.v.on_link_loss)
        self.links.listeners.append(self._tell_gap)

    def start(self) -> None:
        """Start the stubs (if flying stubs) and make the vehicles; :meth:`close`
        undoes whatever of it was done."""
        key = signing_key(self.world.config)
        if not self.urls:
            for agent in self.world.team.agents:
                north, east, _ = self.world.lattice.to_metres(agent.pose)
                home = self.anchor.to_geodetic(north, east, 0.0)
                log = self.out_dir / f"stub_{agent.uav_id}.log"
                # The stub adds its instance (the UAV): each draws losses and GPS noise of
                # its own, from the mission's seed.
                seed = self.world.config.mission.seed * 256
                self.stubs.append(start_stub(agent.uav_id, home, self.v, log, seed))
            self.urls = [s.url for s in self.stubs]
        for i, url in enumerate(self.urls):
            self.vehicles.append(
                make_vehicle(
                    url,
                    backend=self.v.backend,
                    anchor=self.anchor,
                    tlog=self.out_dir / f"flight_{i}.tlog",
                    link_timeout_s=self.v.link_timeout_s,
                    # A sped-up stub streams faster by its factor: keep ~100 samples/s.
                    telemetry_hz=min(10.0, 100.0 / self.time_scale),
                    signing_key=key,
                )
            )

    async def prepare(self, uav: int) -> None:
        """Connect, wait until ready, arm, take off and fly to the start pose."""
        vehicle, v, scale = self.vehicles[uav], self.v, self.time_scale
        await vehicle.open(v.connect_timeout_s)
        self._tell_notes(uav)
        await vehicle.wait_ready(v.ready_timeout_s)
        fw = vehicle.protocols.firmware
        self.say(f"UAV {uav}: {fw.name if fw else 'firmware version unknown'}, ready")
        self._tell_notes(uav)
        home_up_m = self.check_home(uav)
        vehicle.target_limits = TargetLimits.field(
            self.world.field.size_m, v.geofence_margin_m, v.max_altitude_m,
            "the field (field.size_m) ± vehicle.geofence_margin_m, from its ground up to "
            "vehicle.max_altitude_m: the planner proposed a pose outside it",
        )  # fmt: skip
        if v.geofence_margin_m > 0:
            lo, hi = -v.geofence_margin_m, self.world.field.size_m + v.geofence_margin_m
            fence = await vehicle.upload_geofence([(lo, lo), (hi, lo), (hi, hi), (lo, hi)])
            if fence == "none":
                self.warnings.append(
                    f"UAV {uav} ({vehicle.url}) flies WITHOUT a geofence: "
                    + vehicle.protocols.notes[-1]
                )
                self.say("WARNING: " + self.warnings[-1])
            self._tell_notes(uav)
        await vehicle.arm(v.arm_timeout_s)
        start = self.world.lattice.to_metres(self.world.team.agents[uav].pose)
        # The start pose is above the field's ground; a take-off altitude is above home.
        await vehicle.takeoff(
            max(start[2] - home_up_m, 2.0), timeout_s=v.goto_timeout_s / scale + 5.0
        )
        self._tell_notes(uav)  # arming and take-off may have needed a fallback too
        # Into OFFBOARD / GUIDED now, all UAVs at once (PX4 wants a second of setpoints).
        await vehicle.goto(*start)

    def _tell_notes(self, uav: int) -> None:
        """Say the protocol notes of a vehicle not said yet (a fallback it needed)."""
        notes = self.vehicles[uav].protocols.notes
        for note in notes[self._notes_said.get(uav, 0) :]:
            if not note.startswith("NO GEOFENCE"):  # said as a warning
                self.say(f"UAV {uav}: {note}")
        self._notes_said[uav] = len(notes)

    def protocols(self) -> list[dict[str, Any]]:
        """What each vehicle's firmware answered and the protocols picked (summary.json)."""
        return [v.protocols.as_dict() for v in self.vehicles]

    async def fly_to(self, uav: int, pose: Pose) -> tuple[float, float, float]:
        """Send UAV ``uav`` to a lattice pose; returns the target in field metres."""
        target = self.world.lattice.to_metres(pose)
        await self.vehicles[uav].goto(*target)
        return target

    async def wait_arrived(self, uav: int) -> VehiclePose:
        vehicle, v, scale = self.vehicles[uav], self.v, self.time_scale
        return await vehicle.wait_arrived(
            v.stub_arrival_tolerance_m if self.stubs else v.arrival_tolerance_m,
            settle_s=v.settle_s / scale,
            timeout_s=v.goto_timeout_s / scale + 2.0,
        )

    async def watch(self, uav: int) -> None:
        """A UAV's watchdog, once it flies our targets and until cancelled: raise if
        it leaves its flying mode while its link is up (a failsafe or the pilot), or
        goes silent under ``on_link_loss = "abort"``; otherwise mark it lost, and judge
        it when it is heard again."""
        vehicle = self.vehicles[uav]
        while vehicle.target_field is None or vehicle.mode != vehicle.guided_mode:
            await asyncio.sleep(0.05)
        while True:
            await asyncio.sleep(0.1)
            status = self.links.status[uav]
            if status in (Status.FLYING, Status.BACK):
                self._check_flying(uav)
            elif status in (Status.LOST, Status.DROPPED) and self._heard_again(uav):
                await self._link_back(uav)

    def _check_flying(self, uav: int) -> None:
        vehicle = self.vehicles[uav]
        try:
            vehicle.check_link()
        except LinkLost as exc:
            self.link_lost(uav, exc)
            return
        if vehicle.mode != vehicle.guided_mode:
            texts = vehicle.texts_since(time.monotonic() - 5.0)
            self.taken_over[uav] = vehicle.mode  # not ours any more: the abort leaves it
            raise BridgeError(
                f"UAV {uav} ({vehicle.url}): the vehicle switched to {vehicle.mode}"
                + (f" ({texts[-1]})" if texts else "")
                + "; a failsafe or the pilot took over, so the mission stops"
            )

    def link_lost(self, uav: int, exc: LinkLost) -> None:
        """UAV ``uav`` went silent: raise ``exc`` under ``on_link_loss = "abort"``,
        else mark it lost (once)."""
        if self.v.on_link_loss == "abort":
            raise exc
        vehicle = self.vehicles[uav]
        self.links.lost(uav, exc.silent_s, vehicle.mode, vehicle.pose())

    def _heard_again(self, uav: int) -> bool:
        """A heartbeat and a position newer than the loss, and the link not silent."""
        gap, vehicle = self.links.gap(uav), self.vehicles[uav]
        if gap is None or vehicle.silent_s() > self.v.link_timeout_s:
            return False
        return vehicle.heard_since(gap.start_monotonic_s)

    async def _link_back(self, uav: int) -> None:
        """Judge a vehicle heard again: take it back (it rejoins at the next round), or
        leave it alone; the gap records which and why."""
        vehicle, v = self.vehicles[uav], self.v
        mode, armed, pose = vehicle.mode, vehicle.armed, vehicle.pose()
        rejoins = False
        resumable = mode == vehicle.guided_mode or mode in HOLD_MODES
        if self.links.status[uav] is Status.DROPPED:
            self.dropped.add(uav)
            outcome = f"{mode}: out of the mission (vehicle.on_link_loss = 'abort_uav'), "
            outcome += await self._command(uav, v.on_abort)
        elif not armed:
            outcome = f"{mode}, disarmed: it landed during the gap; out of the mission"
        elif resumable or (mode in _FAILSAFE_MODES and v.resume_after_failsafe):
            try:
                if mode != vehicle.guided_mode and pose is not None:
                    await wait_for(vehicle.goto(pose.north_m, pose.east_m, pose.up_m), 5.0)
                rejoins = True
                outcome = (
                    f"still in {mode}" if mode == vehicle.guided_mode
                    else f"{mode}: taken back into {vehicle.guided_mode} where it was"
                ) + f"; rejoins at step {self.links.step + 1}"  # fmt: skip
            except LinkLost:
                return  # silent again: still lost, judged when heard next
            except (BridgeError, TimeoutError) as exc:
                self.taken_over[uav] = mode
                outcome = f"{mode}: taking it back failed ({exc}); left alone"
        else:
            self.taken_over[uav] = mode
            why = (
                "its own failsafe's: left alone, vehicle.resume_after_failsafe = false"
                if mode in _FAILSAFE_MODES
                else "the pilot's or a failsafe's: left alone"
            )
            outcome = f"{mode} ({why})"
        self.links.judged(uav, mode=mode, armed=armed, pose=pose, outcome=outcome, rejoins=rejoins)

    async def _command(self, uav: int, action: str) -> str:
        """Send UAV ``uav`` to RTL / land / hold; says how that went."""
        vehicle = self.vehicles[uav]
        call = {"rtl": vehicle.return_to_launch, "land": vehicle.land, "hold": vehicle.hold}
        try:
            await wait_for(call[action](), _ABORT_COMMAND_S)  # returns in the new mode
        except (BridgeError, TimeoutError) as exc:
            return f"{action} FAILED ({exc})"
        return f"sent to {action}: now {vehicle.mode}"

    def _tell_gap(self, gap: Gap, ended: bool) -> None:
        if ended:
            self.say(f"UAV {gap.uav}: link back after {gap.duration_s:.1f} s: {gap.outcome}")
            return
        what = (
            "it is out of the mission"
            if self.links.policy == "abort_uav"
            else "the team carries on and its turns are skipped until it is back"
        )
        said = f"silent {gap.silent_s:.1f} s, last in {gap.mode_before}"
        self.say(f"UAV {gap.uav}: LINK LOST ({said}); {what}")

    def rejoin_pose(self, uav: int) -> Pose | None:
        """The lattice pose nearest to where UAV ``uav`` is (None without a position)."""
        pose = self.vehicles[uav].pose()
        if pose is None:
            return None
        return self.world.lattice.nearest_pose(pose.north_m, pose.east_m, pose.up_m)

    def check_home(self, uav: int) -> float:
        """Refuse to fly a field that is not where the vehicle is: a wrong
        ``field.origin_*`` would send it hundreds of metres away (or up). Returns how
        high home is above the field's ground."""
        vehicle, cfg = self.vehicles[uav], self.world.config
        h, home = vehicle.home, vehicle.home_field_m
        if h is None or home is None:
            raise MissionError(f"UAV {uav} ({vehicle.url}): the vehicle reported no home")
        north, east, up = home
        size = cfg.field.size_m
        off_m = math.hypot(north - size / 2, east - size / 2)
        limit_m = max(_HOME_OFF_M, 2.0 * size)
        if off_m > limit_m or abs(up) > _HOME_UP_M:
            raise MissionError(
                f"UAV {uav} ({vehicle.url}): its home ({h.lat_deg:.7f}, {h.lon_deg:.7f}, "
                f"{h.alt_amsl_m:.1f} m AMSL) is {off_m:.0f} m from the field's centre and "
                f"{up:+.1f} m from its ground (field.origin_lat_deg/lon_deg/alt_amsl_m = "
                f"{cfg.field.origin_lat_deg}, {cfg.field.origin_lon_deg}, "
                f"{cfg.field.origin_alt_amsl_m}); set field.origin_* to the field's "
                f"south-west corner where the vehicle is (limits: {limit_m:.0f} m, "
                f"{_HOME_UP_M:.0f} m)"
            )
        return up

    async def finish(self, action: str, *, wait_landed: bool) -> list[str]:
        """Send every vehicle to RTL / land / hold (a UAV dropped after a link loss to
        ``on_abort``); returns one line per vehicle."""
        lines = [
            self._finish_one(i, self.v.on_abort if i in self.dropped else action, wait_landed)
            for i in range(len(self.vehicles))
        ]
        return list(await asyncio.gather(*lines))

    async def _finish_one(self, i: int, action: str, wait_landed: bool) -> str:
        vehicle = self.vehicles[i]
        if vehicle.system_id == 0:
            return f"UAV {i}: never connected"
        if i in self.taken_over:
            return (
                f"UAV {i}: left in {self.taken_over[i]} (the pilot's or a failsafe's), "
                f"now {vehicle.mode}"
            )
        if not vehicle.armed:
            return f"UAV {i}: {vehicle.mode}, disarmed"
        gap = self.links.gap(i)
        said = await self._command(i, action)
        if said.startswith(f"{action} FAILED"):
            lost = "" if gap is None else f" (link lost since step {gap.step})"
            return f"UAV {i}: {said}{lost}; take over with the RC or a GCS"
        flown = vehicle.mode  # the mode it went into: RTL, LAND or the hold
        if wait_landed and action != "hold":
            await vehicle.wait_landed(_LANDING_S / self.time_scale + 5.0)
        if vehicle.armed:
            return f"UAV {i}: {vehicle.mode}, armed"
        # What the vehicle did: PX4 shows the mode it was in before RTL once disarmed.
        now = "" if vehicle.mode == flown else f" (heartbeat now {vehicle.mode})"
        return f"UAV {i}: {flown}, landed and disarmed{now}"

    async def close(self) -> None:
        """Close every connection and stop the stubs started here."""
        for vehicle in self.vehicles:
            await vehicle.close()
        for stub in self.stubs:
            stub.interrupt()  # all at once: they stop in parallel
        for stub in self.stubs:
            stub.stop()
