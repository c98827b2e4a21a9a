"""``fly`` never sends a target outside the flight area, whatever the planner says."""

import json

import numpy as np
import pymap3d
import pytest

from autonomy.lattice import Pose
from mavlink_bridge.logs.track import read_track
from missions.cli import main
from missions.config import load_mission
from missions.fleet import Fleet

MISSION = """
[mission]
name = "astray"
steps = 6
seed = 3

[vehicle]
speedup = 20
"""


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_a_target_outside_the_field_is_refused_before_it_is_sent(
    backend, tmp_path, capsys, with_stub, monkeypatch
):
    """The third pose the planner proposes is 1000 lattice steps north of the field
    (about 3 km): fly refuses it
    (exit 2, the error names the coordinate and the bounds), never sends it (the
    vehicle stays inside field ± margin), aborts, and the vehicle returns."""
    real = Fleet.fly_to
    proposed: list[Pose] = []

    async def astray(self, uav, pose):
        proposed.append(pose)
        if len(proposed) == 3:  # the planner gone wrong
            pose = Pose(pose.north + 1000, pose.east, pose.level)
        return await real(self, uav, pose)

    monkeypatch.setattr(Fleet, "fly_to", astray)
    path = tmp_path / "mission.toml"
    path.write_text(MISSION, encoding="utf-8")
    stub, url = with_stub(speedup=20.0)
    out = tmp_path / "run"
    try:
        code = main(["fly", str(path), "--vehicle", url, "--backend", backend,
                     "--out", str(out), "--no-plots"])  # fmt: skip
        mode = stub.mode
    finally:
        stub.stop()
    err = capsys.readouterr().err
    assert code == 2, err
    assert "refused" in err and "north" in err and "not in [-10, 60]" in err, err
    assert "nothing was sent" in err and "vehicle.geofence_margin_m" in err, err
    assert mode in ("RTL", "LAND"), mode
    flight = json.loads((out / "summary.json").read_text(encoding="utf-8"))["flight"]
    assert flight["aborted"] is True and flight["decisions"] == 2, flight
    cfg = load_mission(out / "config.resolved.toml")
    f = cfg.field
    track = read_track(out / "flight_0.tlog")
    ok = np.isfinite(track.lat_deg)
    north, east, _ = pymap3d.geodetic2ned(
        track.lat_deg[ok], track.lon_deg[ok], track.alt_amsl_m[ok],
        f.origin_lat_deg, f.origin_lon_deg, f.origin_alt_amsl_m,
    )  # fmt: skip
    margin = cfg.vehicle.geofence_margin_m
    assert -margin < north.min() and north.max() < f.size_m + margin, (north.min(), north.max())
    assert -margin < east.min() and east.max() < f.size_m + margin, (east.min(), east.max())
