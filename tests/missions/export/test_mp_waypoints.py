"""The Mission Planner .waypoints (QGC WPL 110): its lines, and a round trip."""

import pytest

from missions.config import MissionError
from missions.export.mp_waypoints import read_waypoints
from missions.export.qgc_plan import read_plan
from missions.export.run import load_run, read_trajectory
from missions.export.writer import export_run


@pytest.fixture(scope="module")
def exported(sim_run, tmp_path_factory):
    folder = sim_run()
    out = tmp_path_factory.mktemp("waypoints")
    export_run(folder, out, ["plan", "waypoints"])
    return folder, out


def test_the_file_is_qgc_wpl_110_with_home_first(exported):
    _, out = exported
    lines = (out / "uav0.waypoints").read_text().splitlines()
    assert lines[0] == "QGC WPL 110" and len(lines) == 1 + 1 + 11
    rows = [line.split("\t") for line in lines[1:]]
    assert {len(r) for r in rows} == {12}
    assert [int(r[0]) for r in rows] == list(range(12))
    assert [r[1] for r in rows] == ["1"] + ["0"] * 11  # home is the current item
    home = rows[0]
    assert (home[2], home[3]) == ("0", "16")  # MAV_FRAME_GLOBAL: above mean sea level
    assert float(home[8]) == pytest.approx(47.397742, abs=1e-12) and float(home[10]) == 488.0
    assert [r[3] for r in rows[1:]] == ["22"] + ["16"] * 9 + ["20"]
    assert [r[2] for r in rows[1:]] == ["3"] * 10 + ["2"]
    assert {r[11] for r in rows} == {"1"}


def test_the_waypoints_read_back_as_the_plan_and_the_trajectory(exported):
    folder, out = exported
    back, plan = read_waypoints(out / "uav0.waypoints"), read_plan(out / "uav0.plan")
    assert back.home == plan.home
    assert [(it.command, it.frame, it.lat_deg, it.lon_deg, it.alt_m) for it in back.items] == [
        (it.command, it.frame, it.lat_deg, it.lon_deg, it.alt_m) for it in plan.items]  # fmt: skip
    assert back.items[1].param4 == 0.0  # the plan's NaN yaw, which the format cannot say
    photos = read_trajectory(load_run(folder))
    assert [it.alt_m for it in back.items[1:-1]] == [p.altitude_m for p in photos]


def test_read_waypoints_names_what_is_wrong(exported, tmp_path):
    _, out = exported
    lines = (out / "uav0.waypoints").read_text().splitlines()
    bad = tmp_path / "bad.waypoints"
    bad.write_text("\n".join(["QGC WPL 120", *lines[1:]]))
    with pytest.raises(MissionError, match="first line must be 'QGC WPL 110'"):
        read_waypoints(bad)
    bad.write_text("\n".join([lines[0], lines[1], lines[2].rsplit("\t", 1)[0]]))
    with pytest.raises(MissionError, match="line 3: 11 fields, expected 12"):
        read_waypoints(bad)
    bad.write_text("\n".join([lines[0], lines[1], lines[3]]))
    with pytest.raises(MissionError, match="line 3: index 2, expected 1"):
        read_waypoints(bad)
    bad.write_text("\n".join([lines[0], lines[1].replace("488.0", "high")]))
    with pytest.raises(MissionError, match="line 2: a field is not a number"):
        read_waypoints(bad)
    bad.write_text("QGC WPL 110\n")
    with pytest.raises(MissionError, match="no home item"):
        read_waypoints(bad)
