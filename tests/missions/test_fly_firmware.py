"""``fly`` on stubs that answer like older ArduCopter firmware (3.5): the stream, mode
and fence fallbacks are taken, said in the terminal and recorded in summary.json, and
the mission is the one flown on current firmware."""

import csv
import json
from pathlib import Path

import pytest

from missions.cli import main

MISSION = """
[mission]
name = "old-firmware"
steps = 4
seed = 3

[vehicle]
speedup = 40
stub_flavour = "ardupilot"
stub_firmware = "{firmware}"
"""
FALLBACKS = [
    "REQUEST_MESSAGE UNSUPPORTED → AUTOPILOT_VERSION asked with "
    "REQUEST_AUTOPILOT_CAPABILITIES, home with GET_HOME_POSITION",
    "SET_MESSAGE_INTERVAL UNSUPPORTED → streams asked with REQUEST_DATA_STREAM",
    "no MISSION_FENCE capability → fence uploaded as FENCE_POINTs and FENCE_TOTAL",
    "DO_SET_MODE UNSUPPORTED → modes changed with the SET_MODE message",
]


def fly(tmp_path: Path, backend: str, firmware: str) -> tuple[dict, list]:
    cfg = tmp_path / f"{firmware}.toml"
    cfg.write_text(MISSION.format(firmware=firmware), encoding="utf-8")
    out = tmp_path / f"run-{firmware}"
    assert main(["fly", str(cfg), "--backend", backend, "--out", str(out), "--no-plots"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "trajectory.csv", newline="", encoding="utf-8") as f:
        decisions = [(r["north_index"], r["east_index"], r["level"]) for r in csv.DictReader(f)]
    return summary, decisions


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_old_firmware_flies_by_the_fallbacks_and_says_so(backend, tmp_path, capsys):
    summary, decisions = fly(tmp_path, backend, "legacy")
    said = capsys.readouterr().out
    flight = summary["flight"]
    assert flight["aborted"] is False and summary["steps"] == 4
    (p,) = flight["protocols"]
    assert p["firmware"] == "ArduCopter 3.5.7"
    assert (p["streams"], p["set_mode"], p["fence"]) == (
        "REQUEST_DATA_STREAM", "SET_MODE message", "legacy",
    )  # fmt: skip
    assert sorted(p["notes"]) == sorted(FALLBACKS)
    assert flight["warnings"] == []  # it has a fence: by the legacy protocol
    for line in FALLBACKS[:3]:
        assert f"UAV 0: {line}" in said
    assert "UAV 0: ArduCopter 3.5.7, ready" in said
    assert flight["vehicles"][0].startswith("UAV 0: RTL, landed and disarmed")  # at home
    # The same mission as on current firmware: the fallbacks change how, not what.
    current, current_decisions = fly(tmp_path, backend, "current")
    (q,) = current["flight"]["protocols"]
    assert q["firmware"].startswith("ArduCopter 4.0.7")
    assert (q["streams"], q["fence"], q["notes"]) == ("SET_MESSAGE_INTERVAL", "mission", [])
    assert current_decisions == decisions and len(decisions) == 5
