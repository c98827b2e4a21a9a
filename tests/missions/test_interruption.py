"""SIGINT or SIGTERM at any moment of ``sim``, ``fly`` and ``experiment``: every file
left is whole and parses, nothing half-written hides under a temporary name, and the
summary says whether the run was interrupted."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
TEAM = ROOT / "missions" / "configs" / "table2-real-team.toml"
QUICK = ROOT / "missions" / "configs" / "quickstart.toml"
PNG_END = b"IEND\xaeB`\x82"


def check_file(path: Path) -> None:
    """``path`` is whole: it parses as what its name says."""
    data = path.read_bytes()
    if path.suffix == ".csv":
        rows = list(csv.reader(data.decode("utf-8").splitlines()))
        assert rows and all(len(r) == len(rows[0]) for r in rows), path
    elif path.suffix == ".json":
        json.loads(data)
    elif path.suffix == ".toml":
        tomllib.loads(data.decode("utf-8"))
    elif path.suffix == ".npz":
        with np.load(path) as npz:
            assert all(npz[k].size > 0 for k in npz.files), path
    elif path.suffix == ".png":
        assert data.startswith(b"\x89PNG") and data.endswith(PNG_END), path
    elif path.suffix == ".md":
        data.decode("utf-8")


def check_folder(folder: Path) -> list[dict]:
    """Every file under ``folder`` whole; the summaries found."""
    summaries = []
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        assert ".tmp" not in path.name, f"left behind: {path}"
        check_file(path)
        if path.name == "summary.json":
            summaries.append(json.loads(path.read_text(encoding="utf-8")))
    return summaries


def interrupt(args: list[str], after_s: float, signum: int, cwd: Path) -> int:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "missions.cli", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    time.sleep(after_s)
    proc.send_signal(signum)
    return proc.wait(timeout=120)


# Kill times spread over start-up (~0.8 s), the loop (~1.5 s) and the final writes
# (plots, ~1 s) of a 300-step team run; whichever part each lands in, the files hold.
SIM_POINTS = [(0.5, signal.SIGINT), (1.1, signal.SIGTERM), (1.6, signal.SIGINT),
              (2.1, signal.SIGTERM), (2.6, signal.SIGINT), (3.1, signal.SIGTERM)]  # fmt: skip


@pytest.mark.parametrize(("after_s", "signum"), SIM_POINTS)
def test_sim_interrupted_anywhere_leaves_whole_files(tmp_path, after_s, signum):
    out = tmp_path / "run"
    args = ["sim", str(TEAM), "--out", str(out), "--set", "mission.steps=300"]
    code = interrupt(args, after_s, signum, tmp_path)
    if not out.exists():
        assert code in (130, 143, -signum), code  # stopped before the folder was made
        return
    summaries = check_folder(out)
    if code in (0, -signum):
        # It had done every step: a signal during the final writes waits for them, one
        # after them (the handlers gone, the interpreter ending) ends the process.
        assert summaries and summaries[0]["interrupted"] is False
        assert summaries[0]["steps"] == 300
        return
    assert code == 130, code
    (summary,) = summaries
    assert summary["interrupted"] is True and summary["steps"] < 300


@pytest.mark.parametrize(("after_s", "signum"), [(5.0, signal.SIGINT), (9.0, signal.SIGTERM)])
def test_fly_interrupted_keeps_its_files_and_sends_the_vehicle_home(tmp_path, after_s, signum):
    out = tmp_path / "run"
    args = ["fly", str(QUICK), "--out", str(out), "--backend", "pymavlink",
            "--set", "mission.steps=400"]  # fmt: skip
    code = interrupt(args, after_s, signum, tmp_path)
    assert code == 130, code
    (summary,) = check_folder(out)
    assert summary["interrupted"] is True
    flight = summary["flight"]
    assert flight["aborted"] is True and "interrupted" in flight["abort_reason"]
    assert flight["vehicles"][0].startswith("UAV 0: RTL"), flight["vehicles"]


@pytest.mark.parametrize(("after_s", "signum"), [(3.0, signal.SIGINT), (6.0, signal.SIGTERM)])
def test_experiment_interrupted_keeps_whole_tables(tmp_path, after_s, signum):
    out = tmp_path / "exp"
    args = ["experiment", str(QUICK), "--out", str(out), "--seeds", "6", "--jobs", "2",
            "--vary", "planner.kind=ig,random", "--set", "mission.steps=300"]  # fmt: skip
    code = interrupt(args, after_s, signum, tmp_path)
    assert code in (0, 130), code
    summaries = check_folder(out)
    assert (out / "experiment.json").is_file()
    if code == 130:
        assert any(s["interrupted"] for s in summaries) or len(summaries) < 12
