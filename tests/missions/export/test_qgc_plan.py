"""The QGroundControl .plan: QGC's structure, and a round trip to the trajectory."""

import json
import math

import pymap3d
import pytest

from missions.config import MissionError
from missions.export.qgc_plan import read_plan
from missions.export.run import load_run, read_trajectory
from missions.export.writer import export_run


def _strict(path):
    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.fixture(scope="module")
def plan(sim_run, tmp_path_factory):
    folder = sim_run()
    out = tmp_path_factory.mktemp("plan")
    export_run(folder, out, ["plan"])
    return folder, out / "uav0.plan"


def test_the_plan_has_qgroundcontrols_structure(plan):
    _, path = plan
    data = _strict(path)
    assert {k: data[k] for k in ("fileType", "version", "groundStation")} == {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl"}  # fmt: skip
    assert data["geoFence"] == {"version": 2, "circles": [], "polygons": []}
    assert data["rallyPoints"] == {"version": 2, "points": []}
    m = data["mission"]
    assert (m["version"], m["firmwareType"], m["vehicleType"]) == (2, 12, 2)
    assert m["cruiseSpeed"] > 0 and m["hoverSpeed"] > 0 and m["globalPlanAltitudeMode"] == 1
    assert m["plannedHomePosition"] == [pytest.approx(47.397742, abs=1e-12),
                                        pytest.approx(8.545594, abs=1e-12), 488.0]  # fmt: skip
    items = m["items"]
    assert [it["command"] for it in items] == [22] + [16] * 9 + [20]
    assert [it["doJumpId"] for it in items] == list(range(1, 12))
    for it in items:
        assert it["type"] == "SimpleItem" and it["autoContinue"] is True
        assert len(it["params"]) == 7
        assert all(v is None or isinstance(v, int | float) for v in it["params"])
    for it in items[:-1]:  # QGroundControl wants the three altitude keys or none
        assert it["frame"] == 3 and it["AltitudeMode"] == 1
        assert it["Altitude"] == it["params"][6] and it["AMSLAltAboveTerrain"] is None
        assert it["params"][3] is None  # yaw NaN: the autopilot's heading rule
    assert items[-1]["frame"] == 2 and "Altitude" not in items[-1]


def test_the_plan_reads_back_to_the_trajectory(plan):
    folder, path = plan
    back = read_plan(path)
    photos = read_trajectory(load_run(folder))
    waypoints = [it for it in back.items if it.command == 16]
    assert len(waypoints) == len(photos)
    for it, p in zip(waypoints, photos, strict=True):
        lat, lon, _ = pymap3d.ned2geodetic(p.north_m, p.east_m, -p.altitude_m, 47.397742,
                                           8.545594, 488.0)  # fmt: skip
        assert abs(it.lat_deg - lat) < 1e-7 and abs(it.lon_deg - lon) < 1e-7
        assert it.alt_m == p.altitude_m and math.isnan(it.param4)
    assert back.home.alt_amsl_m == 488.0


def test_a_fly_run_plans_where_it_photographed(fly_run, tmp_path):
    import csv

    export_run(fly_run, tmp_path, ["plan"])
    items = read_plan(tmp_path / "uav0.plan").items[1:-1]
    with (fly_run / "flight.csv").open(newline="") as f:
        flight = [r for r in csv.DictReader(f) if r["event"] == "photo"]
    assert len(items) == len(flight) == 3
    for it, row in zip(items, flight, strict=True):
        assert abs(it.lat_deg - float(row["lat_deg"])) < 1e-7
        assert abs(it.lon_deg - float(row["lon_deg"])) < 1e-7
        assert it.alt_m == float(row["altitude_m"])


def test_one_plan_per_uav_and_the_autopilot_family(sim_run, tmp_path):
    export_run(sim_run("team.uavs=2", "field.cells=80"), tmp_path, ["plan"], autopilot="ardupilot")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["uav0.plan", "uav1.plan"]
    for name in ("uav0.plan", "uav1.plan"):
        assert _strict(tmp_path / name)["mission"]["firmwareType"] == 3
    homes = {tuple(_strict(tmp_path / n)["mission"]["plannedHomePosition"]) for n in
             ("uav0.plan", "uav1.plan")}  # fmt: skip
    assert len(homes) == 2


def test_read_plan_refuses_what_it_cannot_fly(plan, tmp_path):
    _, path = plan
    data = _strict(path)
    bad = tmp_path / "bad.plan"
    bad.write_text("{")
    with pytest.raises(MissionError, match=r"bad\.plan: not JSON"):
        read_plan(bad)
    bad.write_text(json.dumps({**data, "fileType": "Mission"}))
    with pytest.raises(MissionError, match="not a QGroundControl plan"):
        read_plan(bad)
    survey = {"type": "ComplexItem", "complexItemType": "survey"}
    bad.write_text(json.dumps({**data, "mission": {**data["mission"], "items": [survey]}}))
    with pytest.raises(MissionError, match=r"mission\.items\[0\] is not a SimpleItem"):
        read_plan(bad)
    item = {**data["mission"]["items"][1], "params": [0, 0, 0]}
    bad.write_text(json.dumps({**data, "mission": {**data["mission"], "items": [item]}}))
    with pytest.raises(MissionError, match=r"items\[0\]\.params must be a list of 7"):
        read_plan(bad)
    with pytest.raises(MissionError, match="cannot read"):
        read_plan(tmp_path / "missing.plan")
