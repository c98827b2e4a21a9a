"""``uavsense experiment`` on the command line: a file, a resume, the errors."""

import csv


def test_an_experiment_file_runs_resumes_and_writes_its_report(uavsense, tiny_experiment, tmp_path):
    path = tiny_experiment(seeds=1)
    out = tmp_path / "exp"
    first = uavsense("experiment", str(path), "--out", str(out), "--workers", "2")
    assert first.returncode == 0, first.stderr
    assert "tiny: 2 runs" in first.stdout and first.stderr == ""  # no bar off a terminal
    assert (out / "REPORT.md").is_file()
    rows = list(csv.DictReader((out / "runs.csv").read_text().splitlines()))
    assert [r["condition"] for r in rows] == ["small/kind-ig", "small/kind-random"]
    again = uavsense("experiment", str(path), "--out", str(out), "--resume", "--seeds", "2")
    assert again.returncode == 0, again.stderr
    rows = list(csv.DictReader((out / "runs.csv").read_text().splitlines()))
    assert sorted((r["condition"], r["seed"]) for r in rows) == [
        ("small/kind-ig", "0"), ("small/kind-ig", "1"),
        ("small/kind-random", "0"), ("small/kind-random", "1"),
    ]  # fmt: skip


def test_bad_experiment_arguments_fail_with_one_line(uavsense, tiny_experiment, tmp_path):
    res = uavsense("experiment", "table9")
    assert res.returncode != 0 and "no such built-in experiment" in res.stderr
    assert "table1" in res.stderr and "Traceback" not in res.stderr
    res = uavsense("experiment", "table1", "--resume")
    assert res.returncode != 0 and "--resume: give the --out folder" in res.stderr
    res = uavsense("experiment", str(tiny_experiment()), "--vary", "planner.kind=ig")
    assert res.returncode != 0 and "has its own grid" in res.stderr
