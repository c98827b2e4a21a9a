"""What a replay replays: poses, the field frame and its source, clear refusals."""

import pytest

from mavlink_bridge.errors import LogError
from missions.config import MissionError
from missions.replay.photos import ObserveRule
from missions.replay.plan import plan_replay


def test_a_logs_photos_in_the_frame_of_its_home_one_step_each(tmp_path, hover_flight):
    plan = plan_replay(hover_flight(tmp_path / "f.tlog"))
    assert plan.info["anchor"]["from"] == "log home"
    assert plan.info["rule"].startswith("hover") and plan.info["photos"] == 3
    assert plan.config.mission.steps == 2 and plan.config.mission.name == "f"
    assert plan.config.field.origin_lat_deg == pytest.approx(47.397742)
    poses = [plan.poses[(k, 0)][0] for k in range(3)]
    for (n, e, up), (n0, e0) in zip(poses, [(10, 10), (30, 10), (30, 30)], strict=True):
        assert abs(n - n0) < 0.05 and abs(e - e0) < 0.05 and abs(up - 20.0) < 0.01


def test_a_mission_or_set_gives_the_field_frame_instead(tmp_path, hover_flight):
    log = hover_flight(tmp_path / "f.tlog")
    mission = tmp_path / "m.toml"
    mission.write_text("[mission]\nname = 'mine'\n[field]\norigin_lat_deg = 47.3976\n"
                       "origin_lon_deg = 8.5455\norigin_alt_amsl_m = 478.0\n")  # fmt: skip
    plan = plan_replay(log, mission=mission)
    assert plan.info["anchor"]["from"] == "mission" and plan.config.mission.name == "mine"
    n, _, up = plan.poses[(0, 0)][0]
    assert up == pytest.approx(30.0, abs=0.01)  # the field's ground is 10 m below home
    assert n == pytest.approx(10 + 0.000142 * 111_132, abs=0.3)
    shifted = plan_replay(log, overrides=["field.origin_alt_amsl_m=468.0"])
    assert shifted.info["anchor"]["from"] == "log home (origin_alt_amsl_m as given)"
    assert shifted.config.field.origin_lat_deg == pytest.approx(47.397742)
    assert shifted.poses[(0, 0)][0][2] == pytest.approx(40.0, abs=0.01)


def test_photos_from_the_ground_are_left_out_and_counted(tmp_path, hover_flight):
    log = hover_flight(tmp_path / "f.tlog")
    every = ObserveRule("every", period_s=1.0)
    plan = plan_replay(log, observe=every)
    assert plan.info["photos_below_1m_left_out"] == 2  # the 2 s on the ground
    assert plan.info["photos"] == 9 and all(p[2] > 19.0 for p, _ in plan.poses.values())
    with pytest.raises(LogError, match=r"no photo found by the every 1 s rule .*from the ground"):
        plan_replay(log, observe=every, overrides=["field.origin_alt_amsl_m=510.0"])


def test_refusals_name_what_to_do(tmp_path, hover_flight):
    log = hover_flight(tmp_path / "f.tlog")
    with pytest.raises(MissionError, match="a log replays one UAV"):
        plan_replay(log, overrides=["team.uavs=2"])
    with pytest.raises(MissionError, match="no such log file or run folder"):
        plan_replay(tmp_path / "nothing.tlog")
    with pytest.raises(MissionError, match="not a run folder of uavsense fly"):
        plan_replay(tmp_path)
    with pytest.raises(LogError, match="no photo found by the camera rule"):
        plan_replay(log, observe=ObserveRule("camera"))
    with pytest.raises(MissionError, match="unknown section"):
        plan_replay(log, overrides=["nosuch.key=1"])


def test_sysid_picks_one_vehicle_of_a_log_of_two(tmp_path, hover_flight):
    a = hover_flight(tmp_path / "a.tlog", system=1)
    b = hover_flight(tmp_path / "b.tlog", system=2, home=(47.40, 8.55, 500.0))
    both = tmp_path / "both.tlog"
    both.write_bytes(a.read_bytes() + b.read_bytes())
    first = plan_replay(both)
    second = plan_replay(both, system=2)
    assert first.info["logs"][0]["systems"] == [1, 2]
    assert first.config.field.origin_lat_deg == pytest.approx(47.397742)
    assert second.config.field.origin_lat_deg == pytest.approx(47.40)  # its own home
    assert first.info["photos"] == second.info["photos"] == 3
