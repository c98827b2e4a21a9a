"""A bad radio on every vehicle: 20 % of the packets lost each way and 100 ms of delay
each way. Four UAVs still fly the whole mission, with each backend: commands are
retried (and a command whose ACKs were all lost counts once its effect shows), the
setpoints are idempotent."""

import csv
import json
from collections import Counter

import pytest

from missions.cli import main

MISSION = """
[mission]
name = "bad-radio"
steps = 5
seed = 5

[team]
uavs = 4
sharing = "bm"

[vehicle]
speedup = 8
stub_link_loss = 0.2
stub_link_latency_s = 0.1
"""


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_four_uavs_fly_a_whole_mission_over_a_lossy_slow_radio(tmp_path, backend):
    path = tmp_path / "mission.toml"
    path.write_text(MISSION, encoding="utf-8")
    out = tmp_path / "run"
    code = main(["fly", str(path), "--backend", backend, "--out", str(out), "--no-plots"])
    flight = json.loads((out / "summary.json").read_text(encoding="utf-8"))["flight"]
    assert code == 0, flight.get("abort_reason")
    assert flight["aborted"] is False and flight["decisions"] == 4 * 6
    with open(out / "flight.csv", newline="", encoding="utf-8") as f:
        photos = [r for r in csv.DictReader(f) if r["event"] == "photo"]
    assert set(Counter((r["step"], r["uav"]) for r in photos).values()) == {1}
    assert flight["arrival_error_m"]["max"] <= 1e-3  # the stubs still arrive exactly
    assert all("landed and disarmed" in line for line in flight["vehicles"]), flight
    # The stubs really lost packets: their logs say how many.
    for uav in range(4):
        assert "bad radio: lost" in (out / f"stub_{uav}.log").read_text(encoding="utf-8")
