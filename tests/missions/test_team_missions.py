"""Four-UAV missions end to end through the ``uavsense`` command line."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from missions.config import load_mission

TEAM = Path(__file__).parents[2] / "missions" / "configs" / "table2-real-team.toml"
SMALL = ["--set", "field.cells=80", "--set", "mission.steps=15"]


def rows_of(path: Path) -> list[dict]:
    return list(csv.DictReader(path.read_text().splitlines()))


@pytest.mark.parametrize("sharing", ["none", "bs", "bm"])
def test_team_mission_writes_everything_and_is_deterministic(
    tmp_path, sharing, uavsense, run_files
):
    outs = []
    for k in range(2):
        out = tmp_path / f"{sharing}{k}"
        res = uavsense(
            "sim",
            str(TEAM),
            "--out",
            str(out),
            *SMALL,
            "--set",
            f"team.sharing={sharing}",
            "--seed",
            "2",
            *([] if k == 0 else ["--no-plots"]),
        )
        assert res.returncode == 0, res.stderr
        outs.append(out)
    assert run_files <= {p.name for p in outs[0].iterdir()}
    assert (outs[0] / "metrics.csv").read_text() == (outs[1] / "metrics.csv").read_text()
    rows = rows_of(outs[0] / "metrics.csv")
    assert len(rows) == 16 * 5  # 4 UAV rows and one team row per step
    team = [r for r in rows if r["uav"] == "-1"]
    assert len(team) == 16 and all(r["misalignment"] for r in team)
    last = [r for r in rows if r["step"] == "15"]
    assert float(team[-1]["mse"]) == pytest.approx(np.mean([float(r["mse"]) for r in last[:4]]))
    summary = json.loads((outs[0] / "summary.json").read_text())
    assert summary["uavs"] == 4
    assert {"misalignment", "mean_altitude_m"} <= set(summary["final"])
    assert len(summary["start"]) == 4
    belief = np.load(outs[0] / "belief_final.npz")["belief"]
    assert belief.shape == (4, 80, 80)


def test_sharing_lowers_misalignment_and_mse(tmp_path, uavsense):
    final = {}
    for sharing in ("none", "bm"):
        out = tmp_path / sharing
        res = uavsense(
            "sim",
            str(TEAM),
            "--out",
            str(out),
            "--no-plots",
            "--set",
            "field.cells=80",
            "--set",
            "mission.steps=40",
            "--set",
            f"team.sharing={sharing}",
        )
        assert res.returncode == 0, res.stderr
        final[sharing] = json.loads((out / "summary.json").read_text())["final"]
    assert final["bm"]["misalignment"] < final["none"]["misalignment"]
    assert final["bm"]["mse"] < final["none"]["mse"]


def test_resolved_config_records_the_comm_metric_and_every_fusion_rule_loads():
    for metric in ("euclidean", "lattice-box"):
        cfg = load_mission(TEAM, [f"team.comm_metric={metric}"])
        assert cfg.team.comm_metric == metric
    for rule in (
        "bayes",
        "weighted",
        "consensus",
        "log_odds",
        "covariance_intersection",
        "confidence_weighted",
        "dempster_shafer",
    ):
        for planner in ("ig", "igd"):
            cfg = load_mission(TEAM, [f"team.fusion={rule}", f"planner.kind={planner}"])
            assert (cfg.team.fusion, cfg.planner.kind) == (rule, planner)
