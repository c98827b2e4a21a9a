"""``uavsense fly``: the mission's team flown on MAVLink vehicles.

The decision loop is the one ``sim`` runs, :class:`autonomy.loop.Mission`; here each
photo request is answered by flying: the UAV's vehicle flies to the lattice pose and
the virtual camera photographs the terrain from the pose its telemetry reports at
arrival. Each UAV is prepared in an asyncio task of its own (connect, arm, take off,
reach the start pose), all at once; while the mission flies, a watchdog task per UAV
stops it if a failsafe or the pilot takes a vehicle over, and marks a vehicle that goes
silent as lost: ``vehicle.on_link_loss`` says whether the team waits for it (skipping
its turns until it rejoins), goes on without it, or aborts (:mod:`missions.link_loss`).

Abort (an error, Ctrl-C, SIGTERM): every vehicle we still fly is sent to
``vehicle.on_abort`` (RTL by default) and the run folder keeps every step done.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any

from autonomy.loop import Mission, StepDone
from autonomy.sensor import Observation
from autonomy.team import PhotoRequest
from mavlink_bridge.errors import LinkLost
from mavlink_bridge.logs.records import PhotoMarker
from missions.config import MissionConfig, MissionError
from missions.fleet import Fleet
from missions.flight_log import FLIGHT_COLUMNS, FlightLog
from missions.link_loss import Gap
from missions.preflight import check_flight
from missions.progress import Progress
from missions.run_folder import RunFolder
from missions.signals import StopSignals
from missions.view.options import ViewOptions

__all__ = ["fly_mission", "run_fly"]


class _Flight:
    """One mission flown: the loop, the fleet, and rows written while vehicles fly."""

    def __init__(self, run: RunFolder, fleet: Fleet, progress: Progress | None) -> None:
        self.run, self.fleet, self.progress = run, fleet, progress
        self.log = FlightLog(run.table("flight.csv", FLIGHT_COLUMNS))
        # A round's outputs wait for the next target to be sent: they are not part of
        # the decision, and nothing changes the maps until the next photo arrives.
        self._deferred: list[StepDone] = []
        self._photos = [0] * len(run.world.team.agents)  # each UAV's camera-stream position
        fleet.links.listeners.append(self._gap_row)

    async def sense(self, request: PhotoRequest) -> Observation | None:
        """Fly UAV ``request.uav`` to ``request.pose``; the photo from where it got,
        or None when the UAV misses its turn (its link is lost)."""
        links = self.fleet.links
        links.step = request.step
        await self._wait_while_all_lost()
        target = self.run.world.lattice.to_metres(request.pose)
        if not links.flying(request.uav):
            self._skip(request, target)
            return None
        try:
            await self.fleet.fly_to(request.uav, request.pose)
            sent = time.monotonic()
            overhead = self.log.target_sent(sent)
            self.flush()  # the last rows and metrics are written while the vehicle flies
            arrived = await self.fleet.wait_arrived(request.uav)
        except LinkLost as exc:
            self.fleet.link_lost(request.uav, exc)  # raises under on_link_loss = "abort"
            self._skip(request, target)
            return None
        # The decision clock restarts at the telemetry sample that showed arrival.
        self.log.arrived(
            request.step, request.uav, target, arrived, time.monotonic() - sent, overhead
        )
        pose = request.pose
        marker = PhotoMarker(
            time.time(), request.step, request.uav, self._photos[request.uav],
            arrived.north_m, arrived.east_m, arrived.up_m, (pose.north, pose.east, pose.level),
        )  # fmt: skip
        self.fleet.vehicles[request.uav].record_photo(marker)
        self._photos[request.uav] += 1
        world = self.run.world
        return world.camera.observe(
            arrived.north_m, arrived.east_m, arrived.up_m, rng=world.streams.cameras[request.uav]
        )

    def _skip(self, request: PhotoRequest, target: tuple[float, float, float]) -> None:
        self.fleet.links.skipped(request.uav)
        self.log.event(request.step, request.uav, "skipped", target=target, note="link lost")

    def _gap_row(self, gap: Gap, ended: bool) -> None:
        if ended:
            back, pose = gap.step_back, gap.pose_after
            self.log.event(back, gap.uav, "link_back", pose=pose, note=gap.outcome)
        else:
            note = f"silent {gap.silent_s:.1f} s; last heard in {gap.mode_before}"
            self.log.event(gap.step, gap.uav, "link_lost", pose=gap.pose_before, note=note)

    async def _wait_while_all_lost(self) -> None:
        """With every UAV lost, wait (up to ``vehicle.link_wait_s``) for one to be back;
        with none left that could come back, stop the mission."""
        links, v = self.fleet.links, self.run.world.config.vehicle
        deadline = time.monotonic() + v.link_wait_s
        while links.waiting_for_all():
            if time.monotonic() > deadline:
                raise MissionError(
                    f"every vehicle's link has been lost for {v.link_wait_s:g} s "
                    "(vehicle.link_wait_s); their own failsafes have them"
                )
            await asyncio.sleep(0.1)
        if links.none_left():
            outcomes = "; ".join(f"UAV {g.uav}: {g.outcome}" for g in links.gaps)
            raise MissionError(f"no vehicle is left in the mission ({outcomes})")

    def _rejoin(self) -> None:
        """The UAVs taken back since the last round plan from where they are now."""
        for uav in self.fleet.links.rejoining():
            pose = self.fleet.rejoin_pose(uav)
            if pose is not None:
                self.run.world.team.relocate(uav, pose)

    def flush(self) -> None:
        self.log.write()
        while self._deferred:
            done = self._deferred.pop(0)
            self.run.step(done)
            if self.progress is not None:
                self.progress(done.step, self.run.world.config.mission.steps)

    async def mission(self) -> None:
        """Prepare every UAV at once (the first failure cancels the others: no UAV goes
        on arming or climbing while the abort sends the rest home), then fly."""
        try:
            async with asyncio.TaskGroup() as group:
                for i in range(len(self.fleet.vehicles)):
                    group.create_task(self.fleet.prepare(i))
        except ExceptionGroup as failed:
            raise failed.exceptions[0] from None  # the first failure is the reason
        mission = Mission(self.run.world.team, self.run.world.config.mission.steps)
        try:
            for item in mission:
                if isinstance(item, PhotoRequest):
                    photo = await self.sense(item)
                    if photo is None:
                        mission.skip()
                    else:
                        mission.answer(photo)
                else:
                    self._deferred.append(item)
                    self._rejoin()
        finally:
            self.flush()


async def fly_mission(
    run: RunFolder,
    *,
    urls: list[str] | None = None,
    progress: Progress | None = None,
    stop: StopSignals | None = None,
    say: Callable[[str], None] | None = None,
    view: ViewOptions | None = None,
) -> dict[str, Any]:
    """Fly the team of ``run``'s world; rows go to the run folder as they come. Returns
    flight facts (``aborted``, ``abort_reason``, ``vehicles`` after the abort or
    finish, ``protocols`` and ``warnings`` of the vehicles, statistics). A stop
    requested through ``stop`` aborts like Ctrl-C; ``say`` is told the vehicles'
    protocol fallbacks and warnings as they happen. With ``view``, the live web view
    is served from this loop while the vehicles fly (``say`` is told its URL)."""
    fleet = Fleet(run.world, run.out_dir, urls, say)
    flight = _Flight(run, fleet, progress)
    facts: dict[str, Any] = {"backend": run.world.config.vehicle.backend}
    t0 = time.monotonic()
    try:
        fleet.start()
        facts["urls"] = fleet.urls
        async with contextlib.AsyncExitStack() as serving_view:
            if view is not None:
                url = await serving_view.enter_async_context(_serve(run, fleet, view))
                facts["view_url"] = url
                if say is not None:
                    say(f"view: {url}  (open it in a browser)")
            await _supervise(fleet, flight.mission(), facts, stop)
    finally:
        facts["protocols"] = fleet.protocols()
        facts["warnings"] = fleet.warnings
        facts["gaps"] = fleet.links.as_dicts()
        await fleet.close()
        facts["flight_wall_s"] = time.monotonic() - t0
        facts.update(flight.log.stats())
    return facts


def _serve(run: RunFolder, fleet: Fleet, view: ViewOptions) -> AbstractAsyncContextManager[str]:
    """The live view in this loop, with the fleet's vehicle panel (aiohttp is
    imported only for a flight that serves it)."""
    from missions.view.live import serving
    from missions.view.vehicles import fleet_source

    return serving(run.out_dir, view, vehicles=fleet_source(fleet))


class _Interrupter:
    """Turns a stop request into the cancellation of the mission task, until the
    abort begins: the abort itself (every vehicle to RTL) must not be cut short."""

    def __init__(self, task: asyncio.Task[Any]) -> None:
        self.task = task
        self.loop = asyncio.get_running_loop()
        self.armed = True

    def __call__(self) -> None:  # from the signal handler: a thread-safe wake-up only
        self.loop.call_soon_threadsafe(self._fire)

    def _fire(self) -> None:
        if self.armed:
            self.task.cancel()


async def _supervise(
    fleet: Fleet, mission: Any, facts: dict[str, Any], stop: StopSignals | None
) -> None:
    """Run the mission beside one watchdog per UAV; finish, or abort every vehicle.

    A stop request (or, without ``stop``, Ctrl-C through ``asyncio.run``) cancels the
    mission; the abort path then still awaits the vehicles' RTL, and a later stop
    request no longer cancels anything (a second Ctrl-C raises at once).
    ``facts`` gets how it ended."""
    v = fleet.world.config.vehicle
    main = asyncio.current_task()
    interrupter = None if main is None else _Interrupter(main)
    listening = (
        stop.on_stop(interrupter)
        if stop is not None and interrupter is not None
        else contextlib.nullcontext()
    )
    with listening:
        try:
            await _fly(fleet, mission)
            facts["vehicles"] = await fleet.finish(v.on_finish, wait_landed=True)
            facts["aborted"] = False
        except (asyncio.CancelledError, Exception) as exc:
            if interrupter is not None:
                interrupter.armed = False
            interrupted = isinstance(exc, asyncio.CancelledError)
            if interrupted and main is not None:
                main.uncancel()  # the abort below must still be able to await
            facts["aborted"] = True
            facts["abort_reason"] = "interrupted (Ctrl-C or SIGTERM)" if interrupted else str(exc)
            facts["vehicles"] = await fleet.finish(v.on_abort, wait_landed=False)
            facts["abort_exception"] = exc


async def _fly(fleet: Fleet, mission: Any) -> None:
    """The mission beside one watchdog per UAV, until either ends; raises what
    stopped it."""
    tasks = [asyncio.create_task(mission)]
    tasks += [asyncio.create_task(fleet.watch(i)) for i in range(len(fleet.vehicles))]
    try:
        done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:  # the mission ended, or a watchdog stopped it
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    for task in done:
        task.result()


@contextlib.contextmanager
def _bridge_log(path: Path) -> Iterator[None]:
    """The bridge's and MAVSDK's log lines go to the run folder, not the terminal;
    the logger is as it was afterwards."""
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
    root = logging.getLogger("mavlink_bridge")
    level, propagate = root.level, root.propagate
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    root.propagate = False
    try:
        yield
    finally:
        root.removeHandler(handler)
        root.setLevel(level)
        root.propagate = propagate
        handler.close()


def run_fly(
    cfg: MissionConfig,
    out_dir: Path,
    *,
    overwrite: bool = False,
    plots: bool = True,
    progress: Progress | None = None,
    stop: StopSignals | None = None,
    say: Callable[[str], None] | None = None,
    view: ViewOptions | None = None,
) -> dict[str, Any]:
    """Fly one mission into ``out_dir`` on the vehicles of ``vehicle.connect`` (stubs
    started here by default); returns the summary (``sim``'s, plus ``flight``).
    A stop requested through ``stop`` (Ctrl-C, SIGTERM) aborts the flight; ``say`` is
    told what the user should know as it happens (a vehicle flying without a fence).
    With ``view``, the live web view is served while the vehicles fly.

    Raises
    ------
    MissionError
        Bad mission (before anything is written), or the mission was aborted (the
        message says why and where each vehicle is; outputs kept).
    KeyboardInterrupt
        After Ctrl-C / SIGTERM, once the vehicles were sent to ``vehicle.on_abort`` and
        the outputs written.
    """
    check_flight(cfg)
    t_start = time.perf_counter()
    run = RunFolder.create(cfg, out_dir, overwrite=overwrite, tool="uavsense fly", plots=plots)
    facts: dict[str, Any] = {}
    try:
        with _bridge_log(run.path("bridge.log")):
            flight = fly_mission(
                run, urls=cfg.vehicle.urls(), progress=progress, stop=stop, say=say, view=view
            )
            facts = asyncio.run(flight)
    except asyncio.CancelledError as cancelled:  # where no abort path could catch it
        facts = {"aborted": True, "abort_reason": "interrupted", "abort_exception": cancelled}
    finally:
        stopped_by = facts.pop("abort_exception", None)
        summary = run.finish(
            loop_s=facts.get("flight_wall_s", 0.0),
            wall_s=time.perf_counter() - t_start,
            interrupted=bool(facts.get("aborted", True)),
            plots=plots,
            extra={"flight": facts},
        )
    if isinstance(stopped_by, asyncio.CancelledError):
        raise KeyboardInterrupt
    if stopped_by is not None:
        raise MissionError(
            f"mission aborted: {facts['abort_reason']}; vehicles: {'; '.join(facts['vehicles'])}"
            f"; outputs so far in {out_dir}"
        )
    return summary
