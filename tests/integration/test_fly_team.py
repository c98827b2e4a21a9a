"""``uavsense fly`` with two vehicles of each autopilot: a BM-sharing team, and the
pilot who takes one of them over in the middle of the mission.

Each test starts its own pair (homes 4 m apart; ArduCopter system ids 1 and 2; PX4
the first two free instances, ``-i 0`` and ``-i 1`` on UDP 14540 and 14541 on a quiet
machine).
"""

from __future__ import annotations

import time
import tomllib
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.integration.cli import (
    described,
    flight_rows,
    fly_command,
    print_flight,
    run_cli,
    start_cli,
    stop_cli,
    summary,
    wait_rows,
)
from tests.integration.fleet import LANDED_S, Fleet

pytestmark = pytest.mark.sitl

STEPS = 5
FLY_S = 400.0  # wall seconds a 2-UAV 5-step flight may take, boot to landing


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_fly_two_uavs_sharing_bm(
    start_vehicles: Callable[..., Fleet], tmp_path: Path, backend: str
) -> None:
    fleet = start_vehicles(2)
    try:
        monitors = [v.watch() for v in fleet.vehicles]
        since = [m.mark() for m in monitors]
        out = tmp_path / "run"
        t0 = time.monotonic()
        res = run_cli(fly_command(fleet.urls, backend, out, steps=STEPS), FLY_S)
        wall_s = time.monotonic() - t0
        assert res.returncode == 0, described(res)
        facts = summary(out)
        flight = facts["flight"]
        label = f"{fleet.autopilot.name}: fly 2 UAVs (BM), {STEPS} steps, {backend}"
        print_flight(label, flight, wall_s, fleet.autopilot.clock)
        cfg = tomllib.loads((out / "config.resolved.toml").read_text(encoding="utf-8"))
        assert cfg["team"]["uavs"] == 2 and cfg["team"]["sharing"] == "bm", cfg["team"]
        assert flight["aborted"] is False, described(res)
        assert flight["decisions"] == 2 * (STEPS + 1), flight
        assert flight["flight_s"] is not None and flight["flight_s"]["max"] > 0, flight
        rows = flight_rows(out)
        assert sorted(r["uav"] for r in rows) == ["0"] * (STEPS + 1) + ["1"] * (STEPS + 1)
        vehicles = flight["vehicles"]
        assert [v.split(":")[0] for v in vehicles] == ["UAV 0", "UAV 1"], vehicles
        for i, m in enumerate(monitors):
            assert (out / f"flight_{i}.tlog").stat().st_size > 0
            armed = m.wait_armed(True, 1.0, since=since[i])
            m.wait_armed(False, 30.0, since=m.states.index(armed))
    finally:
        fleet.stop()


def test_pilot_takes_uav_0_over(start_vehicles: Callable[..., Fleet], tmp_path: Path) -> None:
    """Mid-mission the pilot switches UAV 0 to a hover mode (ArduCopter LOITER, PX4
    HOLD): fly stops the mission and exits with an error, UAV 0 stays in that mode
    (left alone), UAV 1 returns (RTL) and lands, and the summary says UAV 0 was left
    in the pilot's mode."""
    fleet = start_vehicles(2)
    pilot, guided = fleet.autopilot.pilot_mode, fleet.autopilot.guided_mode
    try:
        m0, m1 = (v.watch() for v in fleet.vehicles)
        out = tmp_path / "run"
        log = tmp_path / "fly.log"
        proc = start_cli(fly_command(fleet.urls, "pymavlink", out, steps=200), log)
        try:
            since = m0.mark()
            wait_rows(out, 3, proc, FLY_S)
            m0.wait_mode(guided, 1.0, since=since)
            taken0, taken1 = m0.mark(), m1.mark()
            m0.set_mode(pilot)  # the pilot
            code = proc.wait(90)
        finally:
            stop_cli(proc)
        output = log.read_text(encoding="utf-8", errors="replace")
        assert code not in (0, 130), f"exit {code}:\n{output}"
        flight = summary(out)["flight"]
        assert flight["aborted"] is True, flight
        vehicles = flight["vehicles"]
        assert len(vehicles) == 2, vehicles
        assert vehicles[0].startswith(f"UAV 0: left in {pilot}"), vehicles
        assert vehicles[1].startswith("UAV 1: RTL"), vehicles
        rtl = m1.wait_mode("RTL", 30.0, since=taken1)
        m1.wait_armed(False, LANDED_S, since=m1.states.index(rtl))
        # UAV 0: nobody changed its mode after the pilot (up to UAV 1's landing).
        modes0 = {s.mode for s in m0.states[taken0:]}
        assert modes0 == {pilot}, f"UAV 0 after the pilot:\n{m0.history()}"
        print(f"\npilot: fly exit {code}; UAV 0:\n{m0.history()}\nUAV 1:\n{m1.history()}")
    finally:
        fleet.stop()
