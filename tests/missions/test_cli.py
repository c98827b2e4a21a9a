"""End to end through the installed ``uavsense`` console script."""

import csv
import json
import shutil
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from missions.config import parse_mission
from missions.signals import StopSignals
from missions.sim import run_sim

ROOT = Path(__file__).parents[2]
SMALL = ["--set", "field.cells=80", "--set", "mission.steps=40"]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory, uavsense):
    out = tmp_path_factory.mktemp("runs") / "small"
    res = uavsense(
        "sim",
        str(ROOT / "missions/configs/quickstart.toml"),
        "--out",
        str(out),
        *SMALL,
        "--seed",
        "3",
    )
    assert res.returncode == 0, res.stderr
    return out, res


def test_sim_writes_every_output_file(small_run, run_files):
    out, res = small_run
    assert run_files <= {p.name for p in out.iterdir()}
    assert "run folder" in res.stdout and res.stderr == ""  # no progress bar off a terminal
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_metrics_summary_and_belief_are_consistent(small_run):
    out, _ = small_run
    rows = list(csv.DictReader((out / "metrics.csv").read_text().splitlines()))
    assert list(rows[0]) == [
        "step",
        "uav",
        "entropy",
        "mse",
        "coverage",
        "altitude_m",
        "x_m",
        "y_m",
        "misalignment",
    ]
    assert [int(r["step"]) for r in rows] == list(range(41))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 40 and summary["interrupted"] is False
    final = summary["final"]
    assert final["mse"] == pytest.approx(float(rows[-1]["mse"]))
    # The running entropy sums float32 cells (RunningMetrics): within 1e-6 relative.
    assert final["entropy"] == pytest.approx(summary["final_exact"]["entropy"], rel=1e-6)
    assert summary["mean_altitude_m"] == pytest.approx(
        np.mean([float(r["altitude_m"]) for r in rows])
    )
    assert summary["ms_per_step"] > 0 and summary["wall_s"] >= summary["loop_s"]
    assert summary["start"][0]["north_index"] == 0 and summary["start"][0]["level"] == 0
    data = np.load(out / "belief_final.npz")
    assert data["belief"].shape == (1, 80, 80)
    assert float(np.mean((data["belief"][0] - data["truth"]) ** 2)) == pytest.approx(final["mse"])
    entropies = [float(r["entropy"]) for r in rows]
    assert entropies[-1] < entropies[0] < 80 * 80 * np.log(2)


def test_resolved_config_reruns_to_the_same_metrics(small_run, tmp_path, uavsense):
    out, _ = small_run
    resolved = out / "config.resolved.toml"
    cfg = parse_mission(tomllib.loads(resolved.read_text()))
    assert cfg.mission.seed == 3 and cfg.field.cells == 80
    res = uavsense("sim", str(resolved), "--out", str(tmp_path / "again"), "--no-plots")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "again" / "metrics.csv").read_text() == (out / "metrics.csv").read_text()


def test_other_seed_gives_another_run(small_run, tmp_path, uavsense):
    out, _ = small_run
    res = uavsense(
        "sim",
        str(ROOT / "missions/configs/quickstart.toml"),
        "--out",
        str(tmp_path / "s4"),
        *SMALL,
        "--seed",
        "4",
        "--no-plots",
    )
    assert res.returncode == 0
    assert (tmp_path / "s4" / "metrics.csv").read_text() != (out / "metrics.csv").read_text()


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[sensor]\nfov_degrees = 30\n", "sensor.fov_degrees: unknown key"),
        ("[sensor]\nfov_deg = -30\n", "sensor.fov_deg = -30"),
        ('[field]\nterrain = "image"\nimage = "missing.tif"\n', "field.image = 'missing.tif'"),
    ],
)
def test_bad_mission_exits_nonzero_with_one_line_and_writes_nothing(
    tmp_path, text, needle, uavsense
):
    mission = tmp_path / "bad.toml"
    mission.write_text(text)
    out = tmp_path / "out"
    res = uavsense("sim", str(mission), "--out", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in res.stderr
    assert not out.exists()


def test_an_unreadable_image_is_reported_before_any_output(tmp_path, uavsense):
    (tmp_path / "fake.tif").write_text("not a tiff")
    mission = tmp_path / "m.toml"
    mission.write_text('[field]\nterrain = "image"\nimage = "fake.tif"\n')
    res = uavsense("sim", str(mission), "--out", str(tmp_path / "out"))
    assert res.returncode == 2 and "field.image" in res.stderr
    assert not (tmp_path / "out").exists()


def test_refuses_to_overwrite_a_run_folder(small_run, uavsense):
    out, _ = small_run
    res = uavsense("sim", str(ROOT / "missions/configs/quickstart.toml"), "--out", str(out), *SMALL)
    assert res.returncode == 2 and "--overwrite" in res.stderr


def test_interrupted_run_keeps_what_was_done(tmp_path):
    cfg = parse_mission({"field": {"cells": 60}, "mission": {"steps": 50}})

    def progress(step, total):
        if step == 12:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sim(cfg, tmp_path / "cut", progress=progress, plots=False)
    summary = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["steps"] == 12
    rows = list(csv.DictReader((tmp_path / "cut" / "metrics.csv").read_text().splitlines()))
    assert len(rows) == 13
    assert (tmp_path / "cut" / "belief_final.npz").is_file()


@pytest.mark.parametrize(("stop_at", "interrupted", "steps"), [(20, True, 20), (30, False, 30)])
def test_a_stop_ends_the_run_after_its_step_unless_it_was_the_last(
    tmp_path, stop_at, interrupted, steps
):
    # A signal landing during the last step used to mark a complete run interrupted.
    cfg = parse_mission({"field": {"cells": 60}, "mission": {"steps": 30}})
    stop = StopSignals()

    def progress(step, total):
        if step == stop_at:
            signal.raise_signal(signal.SIGTERM)

    out = tmp_path / "run"
    with stop.installed():
        if interrupted:
            with pytest.raises(KeyboardInterrupt):
                run_sim(cfg, out, progress=progress, stop=stop, plots=False)
        else:
            run_sim(cfg, out, progress=progress, stop=stop, plots=False)
    assert stop.signum == signal.SIGTERM
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is interrupted and summary["steps"] == steps


def test_real_terrain_mission_on_the_shipped_image(tmp_path, uavsense):
    res = uavsense(
        "sim",
        str(ROOT / "missions/configs/table1-real-46.toml"),
        "--out",
        str(tmp_path / "real"),
        "--set",
        "mission.steps=30",
        "--set",
        "planner.kind=sweep",
        "--no-plots",
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "real" / "summary.json").read_text())
    assert 0.3 < summary["terrain_vegetation_fraction"] < 0.42
    assert summary["sweep_level"] == 3


def test_terrain_preview(tmp_path, uavsense):
    res = uavsense(
        "terrain", "--radius", "2", "--cells", "64", "--seed", "1", "--out", str(tmp_path / "t.npy")
    )
    assert res.returncode == 0, res.stderr
    t = np.load(tmp_path / "t.npy")
    assert t.shape == (64, 64) and set(np.unique(t)) <= {0, 1}
    res = uavsense(
        "terrain",
        "--image",
        str(ROOT / "missions/data/neon-osbs029-10cm.tif"),
        "--out",
        str(tmp_path / "real.png"),
    )
    assert res.returncode == 0 and "vegetation fraction 0.36" in res.stdout
    assert (tmp_path / "real.png").read_bytes()[:4] == b"\x89PNG"


def test_sigterm_ends_a_run_and_keeps_what_was_done(tmp_path):
    import time

    out = tmp_path / "long"
    exe = shutil.which("uavsense")
    cmd = [exe] if exe else [sys.executable, "-m", "missions.cli"]
    proc = subprocess.Popen(
        [
            *cmd,
            "sim",
            str(ROOT / "missions/configs/quickstart.toml"),
            "--out",
            str(out),
            "--set",
            "mission.steps=100000",
            "--no-plots",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        metrics = out / "metrics.csv"
        while time.monotonic() < deadline:
            if metrics.is_file() and metrics.read_text().count("\n") > 20:
                break
            time.sleep(0.05)
        proc.terminate()
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and 20 <= summary["steps"] < 100000
    rows = (out / "metrics.csv").read_text().strip().splitlines()
    assert len(rows) >= summary["steps"] + 1


def test_help_speaks_to_users(uavsense):
    res = uavsense("--help")
    assert res.returncode == 0
    out = res.stdout
    assert "UAV active sensing" in out and "examples:" in out
    for command in ("sim", "fly", "experiment", "stub", "doctor", "terrain"):
        assert command in out
    assert "``" not in out and ":class:" not in out and ":func:" not in out  # no reST markup
    fly = uavsense("fly", "--help").stdout
    assert "--vehicle" in fly and "udpin://127.0.0.1:14540" in fly


def test_a_vehicle_url_reaches_the_config_as_a_value(tmp_path, capsys):
    from missions.cli import main

    mission = ROOT / "missions/configs/quickstart.toml"
    # A quote in a URL is not TOML to be pasted: it is a (bad) URL, and said so.
    code = main(["fly", str(mission), "--vehicle", "udpin://127.0.0.1:14'540", "--out",
                 str(tmp_path / "run")])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert 'connection URL "udpin://127.0.0.1:14\'540"' in err and "TOML" not in err
    assert not (tmp_path / "run").exists()


def test_no_plots_writes_no_picture_at_all(tmp_path, uavsense):
    out = tmp_path / "run"
    res = uavsense(
        "sim", str(ROOT / "missions/configs/quickstart.toml"), "--out", str(out), *SMALL,
        "--no-plots",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    names = {p.name for p in out.iterdir()}
    assert not [n for n in names if n.endswith(".png")]
    assert {"summary.json", "metrics.csv", "belief_final.npz"} <= names


def test_doctor_stops_at_the_first_sigterm_while_it_listens(free_udp_port):
    import signal
    import time

    exe = shutil.which("uavsense")
    cmd = [exe] if exe else [sys.executable, "-m", "missions.cli"]
    proc = subprocess.Popen(
        [*cmd, "doctor", f"udpin://127.0.0.1:{free_udp_port()}", "--timeout-s", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        time.sleep(1.5)  # listening for a heartbeat that never comes
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and took < 5, err
    assert "interrupted" in err
