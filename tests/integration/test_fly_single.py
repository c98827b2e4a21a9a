"""``uavsense fly`` with one vehicle of each autopilot: a short mission with each
backend (on a fresh vehicle, then again once it landed), the geofence it leaves on the
vehicle, the vehicle's own log of the flight replayed, and Ctrl-C in the middle of a
mission.

Each backend's flights share one vehicle; a Ctrl-C test starts its own.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import signal
import time
import tomllib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
import pytest

from mavlink_bridge.logs.track import Track, read_track
from tests.integration.cli import (
    described,
    flight_rows,
    fly_command,
    print_flight,
    replay_command,
    run_cli,
    start_cli,
    stop_cli,
    summary,
    wait_rows,
)
from tests.integration.fleet import LANDED_S, Autopilot, Fleet
from tests.integration.monitor import FenceItem, Monitor

pytestmark = pytest.mark.sitl

BACKENDS = ("pymavlink", "mavsdk")
STEPS = 5
FLY_S = 300.0  # wall seconds a 5-step flight may take, boot to landing
# Each photo's hover held 0.6 s of vehicle time: the replay of the vehicle's own log
# finds photos by the hover rule (0.5 s below 0.3 m/s), and without a settle time the
# vehicle hovers only while the mission decides (0.37-0.49 s at some photos of a PX4
# flight), which is no property of the flight. Arrival then means 0.6 s below 0.2 m/s
# in a row, in the same estimate the log keeps: a hover the rule must find. (A second's
# settle passed too, but PX4's speed estimate crosses 0.2 m/s within a
# second often enough to make its flights half as long again: 108-140 s, against
# 75-88 s with 0.6 s and 39-65 s with none.)
SETTLE = ("--set", "vehicle.settle_s=0.6")
FENCE_VERTEX = 5001  # MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION


@dataclass
class Flight:
    """One ``fly`` run and what the monitor saw of it."""

    autopilot: Autopilot
    out: Path
    code: int
    log: str
    wall_s: float
    monitor: Monitor
    since: int  # the monitor's first state of this flight
    fence_before: int  # fence items on the vehicle before it (cleared: 0)
    fence_after: list[FenceItem]  # read back right after it
    onboard_log: Path | None  # a copy of the vehicle's own log, right after it

    @property
    def summary(self) -> dict[str, Any]:
        return summary(self.out)


def fly_on(fleet: Fleet, backend: str, out: Path) -> Flight:
    """A 5-step flight on ``fleet``'s vehicle (on the ground, its fence cleared)."""
    for v in fleet.vehicles:
        v.land_if_flying()
    m = fleet[0].watch()
    m.clear_fence()
    fence_before = len(m.download_fence())
    since = m.mark()
    t0 = time.monotonic()
    res = run_cli(fly_command(fleet.urls, backend, out, steps=STEPS, extra=SETTLE), FLY_S)
    wall_s = time.monotonic() - t0
    fence = m.download_fence()
    logs = fleet[0].process.onboard_logs()
    onboard = None
    if logs:  # the newest (the flight's), copied now: the next flight may add to it
        onboard = out.parent / f"onboard{logs[-1].suffix}"
        shutil.copyfile(logs[-1], onboard)
    return Flight(
        fleet.autopilot, out, res.returncode, described(res), wall_s, m, since, fence_before,
        fence, onboard,
    )  # fmt: skip


@pytest.fixture(scope="module")
def flights(
    start_vehicles: Callable[..., Fleet], tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Callable[[str, int], Flight]]:
    """``flights(backend, k)``: the ``k``-th 5-step flight (1 or 2) with ``backend`` on
    a SITL of its own, booted for it: the first on a fresh vehicle, the second on the
    same vehicle once the first has landed (in RTL). Flown when first asked for."""
    fleets: dict[str, Fleet] = {}
    done: dict[tuple[str, int], Flight] = {}

    def flight(backend: str, k: int) -> Flight:
        if (backend, k) not in done:
            for earlier in range(1, k):
                flight(backend, earlier)
            if backend not in fleets:
                fleets[backend] = start_vehicles(1)
            out = tmp_path_factory.mktemp(f"fly-{backend}-{k}") / "run"
            done[backend, k] = fly_on(fleets[backend], backend, out)
        return done[backend, k]

    yield flight
    for fleet in fleets.values():
        fleet.stop()


def check_flight(f: Flight, label: str) -> None:
    """Exit 0, one decision per step and the first, flight times, a tlog, and the
    monitor saw the vehicle armed for it and disarmed after it landed."""
    assert f.code == 0, f.log
    facts = f.summary["flight"]
    print_flight(f"{f.autopilot.name}: {label}", facts, f.wall_s, f.autopilot.clock)
    assert facts["aborted"] is False, f.log
    assert facts["decisions"] == STEPS + 1, facts
    flight_s = facts["flight_s"]
    assert flight_s is not None and 0 < flight_s["mean"] <= flight_s["max"], facts
    assert len(flight_rows(f.out)) == STEPS + 1
    vehicles = facts["vehicles"]
    # What it did: returned, landed and disarmed (the report once said only a mode).
    assert len(vehicles) == 1 and vehicles[0].startswith("UAV 0: RTL, landed and disarmed"), (
        vehicles
    )
    assert (f.out / "flight_0.tlog").stat().st_size > 0
    armed = f.monitor.wait_armed(True, 1.0, since=f.since)
    f.monitor.wait_armed(False, 30.0, since=f.monitor.states.index(armed))


@pytest.mark.parametrize("backend", BACKENDS)
def test_fly_one_uav(flights: Callable[[str, int], Flight], backend: str) -> None:
    check_flight(flights(backend, 1), f"fly 1 UAV, {STEPS} steps, {backend}")


@pytest.mark.parametrize("backend", BACKENDS)
def test_fly_again_after_landing(flights: Callable[[str, int], Flight], backend: str) -> None:
    """The next flight of the day: the vehicle landed by RTL (ArduCopter stays in RTL,
    PX4 shows OFFBOARD again: each must be armed from there)."""
    first = flights(backend, 1)
    assert first.code == 0, f"the first flight failed:\n{first.log}"
    check_flight(flights(backend, 2), f"fly 1 UAV again, {STEPS} steps, {backend}")


def _local_ne(lat_deg: float, lon_deg: float, origin: dict[str, float]) -> tuple[float, float]:
    n, e, _ = pymap3d.geodetic2ned(
        lat_deg, lon_deg, origin["alt"], origin["lat"], origin["lon"], origin["alt"]
    )
    return float(n), float(e)


@pytest.mark.parametrize("backend", BACKENDS)
def test_geofence_is_the_field_plus_margin(
    flights: Callable[[str, int], Flight], backend: str
) -> None:
    """After a flight the vehicle's fence is one inclusion polygon: the field's
    corners (``field.size_m`` square from the SW-corner anchor) ± the margin."""
    f = flights(backend, 1)
    assert f.fence_before == 0, "the fence was not cleared before the flight"
    cfg = tomllib.loads((f.out / "config.resolved.toml").read_text(encoding="utf-8"))
    fld, margin = cfg["field"], cfg["vehicle"]["geofence_margin_m"]
    assert margin > 0
    origin = {"lat": fld["origin_lat_deg"], "lon": fld["origin_lon_deg"],
              "alt": fld["origin_alt_amsl_m"]}  # fmt: skip
    lo, hi = -margin, fld["size_m"] + margin
    items = f.fence_after
    assert len(items) == 4, f"fence items on the vehicle: {items}"
    assert all(i.command == FENCE_VERTEX and i.param1 == 4 for i in items), items
    got = [_local_ne(i.lat_deg, i.lon_deg, origin) for i in items]
    corners = {(lo, lo), (hi, lo), (hi, hi), (lo, hi)}
    for corner in corners:  # each corner once, to a centimetre (1e-7° ≈ 1 cm)
        near = [v for v in got if math.dist(v, corner) < 0.05]
        assert len(near) == 1, f"corner {corner} (north, east m): vertices {got}"
    for a, b in zip(got, got[1:] + got[:1], strict=True):  # a rectangle, not a bow tie
        assert min(abs(a[0] - b[0]), abs(a[1] - b[1])) < 0.05, got


def _enu_m(
    track: Track, origin: tuple[float, float, float], *, armed_only: bool = False
) -> np.ndarray:
    """The track's positions (where it has one; only while armed if ``armed_only``)
    in metres east, north, up of ``origin``, shape (n, 3)."""
    ok = np.isfinite(track.lat_deg) & np.isfinite(track.lon_deg) & np.isfinite(track.alt_amsl_m)
    if armed_only:
        ok &= track.armed
    east, north, up = pymap3d.geodetic2enu(
        track.lat_deg[ok], track.lon_deg[ok], track.alt_amsl_m[ok], *origin
    )
    return np.stack([east, north, up], axis=1)


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Each point's distance to the polyline through ``line``'s points in order:
    (n, 3), (m, 3) → (n,). Time-free, so two logs of one flight compare whatever
    their clocks."""
    a, ab = line[:-1], np.diff(line, axis=0)
    length2 = np.maximum((ab**2).sum(axis=1), 1e-12)
    out = np.empty(len(points))
    for i in range(0, len(points), 64):  # chunks keep the (64, m, 3) temporaries small
        p = points[i : i + 64, None, :]
        s = np.clip(((p - a) * ab).sum(axis=2) / length2, 0.0, 1.0)
        out[i : i + 64] = np.sqrt(((p - (a + s[..., None] * ab)) ** 2).sum(axis=2)).min(axis=1)
    return out


def _replayed_photos(log: Path, mission: Path, out: Path) -> np.ndarray:
    """``uavsense replay`` of ``log`` in ``mission``'s field frame, hover rule: the
    photo poses it found, (n, 3) north, east, altitude metres."""
    cmd = replay_command(log, out, "--mission", str(mission), "--observe", "hover")
    res = run_cli(cmd, 120)
    assert res.returncode == 0, described(res)
    with open(out / "trajectory.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return np.array([[float(r[k]) for k in ("north_m", "east_m", "altitude_m")] for r in rows])


def test_the_vehicles_own_log_replays_the_flown_track(
    flights: Callable[[str, int], Flight], autopilot: Autopilot, tmp_path: Path
) -> None:
    """The log the autopilot wrote on board (PX4's ULog, ArduCopter's DataFlash .bin)
    holds the track the flight's tlog has, to GPS resolution (1e-7° ≈ 1 cm), and the
    photos ``uavsense replay`` of it finds (hover rule) lie on that track too."""
    f = flights("pymavlink", 1)
    assert f.code == 0, f"the flight failed:\n{f.log}"
    assert f.onboard_log is not None, f"{autopilot.name} wrote no log of the flight"
    tlog = f.out / "flight_0.tlog"
    own, onboard = read_track(tlog, system=f.monitor.system_id), read_track(f.onboard_log)
    assert onboard.format == {"px4": "ulog", "arducopter": "dataflash"}[autopilot.name]
    first = int(np.flatnonzero(np.isfinite(own.lat_deg))[0])
    origin = (own.lat_deg[first], own.lon_deg[first], own.alt_amsl_m[first])
    flown = _enu_m(own, origin, armed_only=True)
    assert len(flown) > 100, f"only {len(flown)} armed samples in the tlog"
    off_m = _distance_to_polyline(flown, _enu_m(onboard, origin))
    print(
        f"\n{autopilot.name}: {len(flown)} armed tlog samples off the {onboard.format} track by "
        f"median {np.median(off_m):.3f} m, max {off_m.max():.3f} m"
    )
    assert off_m.max() <= 0.05, f"the tlog leaves the on-board track by up to {off_m.max():.3f} m"

    # uavsense replay of the on-board log, in the flight's field frame: the photos it
    # finds (hover rule) lie on the flight's track as its tlog has it.
    mission = f.out / "config.resolved.toml"
    photos = _replayed_photos(f.onboard_log, mission, tmp_path / "replay")
    cfg = tomllib.loads(mission.read_text(encoding="utf-8"))["field"]
    anchor = (cfg["origin_lat_deg"], cfg["origin_lon_deg"], cfg["origin_alt_amsl_m"])
    east, north, up = _enu_m(own, anchor, armed_only=True).T
    photo_off_m = _distance_to_polyline(photos, np.stack([north, east, up], axis=1))
    print(f"{len(photos)} photos replayed from it, off the tlog's track by at most "
          f"{photo_off_m.max():.3f} m")  # fmt: skip
    assert len(photos) >= STEPS, f"{len(photos)} photos found in the on-board log"
    assert photo_off_m.max() <= 0.05, f"photos off the tlog's track by {photo_off_m} m"


@pytest.mark.parametrize("backend", BACKENDS)
def test_ctrl_c_mid_mission_sends_the_vehicle_home(
    start_vehicles: Callable[..., Fleet], tmp_path: Path, backend: str
) -> None:
    """Ctrl-C (SIGINT to fly's process group, as a terminal sends it) after 3 arrivals:
    exit 130, the summary says interrupted, and the vehicle goes RTL, then disarms.
    On a fresh SITL (whatever an earlier flight left does not matter here)."""
    fleet = start_vehicles(1)
    try:
        m = fleet[0].watch()
        out = tmp_path / "run"
        proc = start_cli(fly_command(fleet.urls, backend, out, steps=200), tmp_path / "fly.log")
        try:
            since = m.mark()
            wait_rows(out, 3, proc, FLY_S)
            m.wait_mode(fleet.autopilot.guided_mode, 1.0, since=since)
            interrupted = m.mark()
            os.killpg(proc.pid, signal.SIGINT)
            code = proc.wait(60)
        finally:
            stop_cli(proc)
        log = (tmp_path / "fly.log").read_text(encoding="utf-8", errors="replace")
        assert code == 130, log
        facts = summary(out)
        assert facts["interrupted"] is True and facts["flight"]["aborted"] is True, facts["flight"]
        vehicles = facts["flight"]["vehicles"]
        assert len(vehicles) == 1 and vehicles[0].startswith("UAV 0: RTL"), vehicles
        rtl = m.wait_mode("RTL", 30.0, since=interrupted)
        m.wait_armed(False, LANDED_S, since=m.states.index(rtl))
        rows = len(flight_rows(out))
        print(f"\nCtrl-C ({backend}) after {rows} arrivals; monitor:\n{m.history()}")
    finally:
        fleet.stop()
