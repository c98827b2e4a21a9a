"""A UAV's photos as mission items: the commands, frames and altitude datum."""

import math

import pymap3d
import pytest

from missions.config import MissionError
from missions.export.mission_items import uav_missions
from missions.export.run import load_run, read_trajectory


def test_take_off_a_waypoint_per_photo_and_return(sim_run):
    run = load_run(sim_run())
    photos = read_trajectory(run)
    (m,) = uav_missions(run, photos)
    assert m.uav == 0 and m.steps == tuple(range(9))
    assert [it.command for it in m.items] == [22] + [16] * 9 + [20]
    assert [it.frame for it in m.items] == [3] * 10 + [2]
    takeoff, *waypoints, rtl = m.items
    # Home on the ground under the first photo; altitudes above home = above the field.
    assert (m.home.lat_deg, m.home.lon_deg, m.home.alt_amsl_m) == (
        pytest.approx(47.397742, abs=1e-12), pytest.approx(8.545594, abs=1e-12), 488.0)  # fmt: skip
    assert (takeoff.lat_deg, takeoff.lon_deg) == (m.home.lat_deg, m.home.lon_deg)
    assert takeoff.alt_m == photos[0].altitude_m
    for it, p in zip(waypoints, photos, strict=True):
        lat, lon, _ = pymap3d.ned2geodetic(p.north_m, p.east_m, -p.altitude_m, 47.397742,
                                           8.545594, 488.0)  # fmt: skip
        assert (it.lat_deg, it.lon_deg, it.alt_m) == (lat, lon, p.altitude_m)
        assert (it.param1, it.param2, it.param3) == (0.0, 0.3, 0.0)  # arrival_tolerance_m
        assert math.isnan(it.param4) and it.autocontinue
    assert rtl.params == (0.0,) * 7


def test_a_team_gets_one_mission_each_with_its_own_home(sim_run):
    run = load_run(sim_run("team.uavs=3", "field.cells=80"))
    photos = read_trajectory(run)
    missions = uav_missions(run, photos)
    assert [m.uav for m in missions] == [0, 1, 2]
    for m in missions:
        mine = [p for p in photos if p.uav == m.uav]
        first = run.anchor.to_geodetic(mine[0].north_m, mine[0].east_m, 0.0)
        assert (m.home.lat_deg, m.home.lon_deg) == first[:2]
        assert [it.alt_m for it in m.items[1:-1]] == [p.altitude_m for p in mine]
    assert len({(m.home.lat_deg, m.home.lon_deg) for m in missions}) == 3  # three corners


def test_home_above_the_field_lowers_every_relative_altitude(sim_run):
    run = load_run(sim_run())
    photos = read_trajectory(run)
    (m,) = uav_missions(run, photos, home_alt_amsl_m=490.5, hold_s=2.0, acceptance_radius_m=1.0)
    assert m.home.alt_amsl_m == 490.5
    assert [it.alt_m for it in m.items[:-1]] == pytest.approx(
        [photos[0].altitude_m - 2.5] + [p.altitude_m - 2.5 for p in photos])  # fmt: skip
    assert {(it.param1, it.param2) for it in m.items[1:-1]} == {(2.0, 1.0)}


@pytest.mark.parametrize(
    ("option", "value"),
    [("hold_s", -1.0), ("acceptance_radius_m", math.nan), ("home_alt_amsl_m", math.inf)],
)
def test_bad_options_are_named(sim_run, option, value):
    run = load_run(sim_run())
    with pytest.raises(MissionError, match=f"{option} = "):
        uav_missions(run, read_trajectory(run), **{option: value})
