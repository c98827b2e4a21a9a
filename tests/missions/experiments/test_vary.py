import csv
from pathlib import Path

import numpy as np
import pytest

from missions.config import MissionError
from missions.experiments import conditions_from_vary, run_experiment

QUICK = Path(__file__).parents[3] / "missions" / "configs" / "quickstart.toml"
TINY = ["field.cells=60", "mission.steps=15"]


def test_conditions_are_the_cartesian_product_of_the_varied_keys():
    conds = conditions_from_vary(["planner.kind=ig,sweep", "sensor.fov_deg=30,46"])
    assert [c.label for c in conds] == [
        "kind-ig_fov_deg-30",
        "kind-ig_fov_deg-46",
        "kind-sweep_fov_deg-30",
        "kind-sweep_fov_deg-46",
    ]
    assert conds[1].overrides == ["planner.kind=ig", "sensor.fov_deg=46"]
    assert [c.label for c in conditions_from_vary([])] == ["base"]
    with pytest.raises(MissionError, match="--vary"):
        conditions_from_vary(["planner.kind"])


def test_experiment_runs_every_condition_and_seed_and_averages_them(tmp_path):
    out = tmp_path / "exp"
    table = run_experiment(
        QUICK, out, vary=["planner.kind=ig,random"], seeds=2, base_overrides=TINY, jobs=2
    )
    assert [e["condition"] for e in table] == ["kind-ig", "kind-random"]
    runs = list(csv.DictReader((out / "runs.csv").read_text().splitlines()))
    assert len(runs) == 4 and {r["seed"] for r in runs} == {"0", "1"}
    for entry in table:
        mine = [float(r["mse"]) for r in runs if r["condition"] == entry["condition"]]
        assert entry["mse"] == pytest.approx(np.mean(mine))
        assert entry["mse_std"] == pytest.approx(np.std(mine, ddof=1))
    assert (out / "kind-ig" / "seed1" / "summary.json").is_file()
    assert "| kind-random | 2 |" in (out / "table.md").read_text()


def test_a_bad_condition_fails_before_any_run(tmp_path):
    with pytest.raises(MissionError, match=r"planner\.kind = 'astar'"):
        run_experiment(
            QUICK,
            tmp_path / "exp",
            vary=["planner.kind=ig,astar"],
            seeds=1,
            base_overrides=TINY,
            jobs=1,
        )
    assert not (tmp_path / "exp").exists()


def test_a_stop_ends_the_sweep_soon_and_the_running_runs_keep_what_they_did(tmp_path):
    import json
    import os
    import signal
    import threading
    import time

    from missions.signals import StopSignals

    out = tmp_path / "exp"
    stop = StopSignals()

    done = threading.Event()  # the sweep returned: no signal may follow (pytest's own)

    def stop_once_both_run() -> None:
        # SIGTERM once both workers have stepped (on a loaded machine their start-up
        # alone can take seconds: a fixed delay would stop them before they began).
        # Step 2's row, not step 1's: a worker paused between step 1's row and its
        # record of the step (seen once in CI) would stop with 0 steps done.
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not done.is_set():
            metrics = list(out.glob("base/seed*/metrics.csv"))
            if len(metrics) == 2 and all(len(m.read_bytes().splitlines()) > 2 for m in metrics):
                break
            time.sleep(0.05)
        if not done.is_set():
            killed_at.append(time.monotonic())
            os.kill(os.getpid(), signal.SIGTERM)

    # Each run would take minutes: 100000 steps.
    killer = threading.Thread(target=stop_once_both_run, daemon=True)
    killed_at: list[float] = []
    try:
        with stop.installed(), pytest.raises(KeyboardInterrupt):
            killer.start()
            run_experiment(
                QUICK, out, seeds=4, jobs=2, stop=stop,
                base_overrides=["field.cells=60", "mission.steps=100000"],
            )  # fmt: skip
    finally:
        done.set()
        killer.join()
    took = time.monotonic() - killed_at[0]  # from the stop to the end of the sweep
    assert stop.signum == signal.SIGTERM and took < 30
    summaries = [json.loads(p.read_text()) for p in out.glob("base/seed*/summary.json")]
    assert len(summaries) == 2  # the two runs in flight; the others never started
    assert all(s["interrupted"] and 0 < s["steps"] < 100000 for s in summaries), [
        (s["interrupted"], s["steps"]) for s in summaries
    ]


def test_the_experiment_file_spells_its_overrides_as_set_does(tmp_path):
    import json

    from missions.config import parse_override

    out = tmp_path / "exp"
    overrides = [*TINY, ("vehicle.connect", "udpin://0.0.0.0:14540"), ("sensor.fov_deg", 46)]
    run_experiment(QUICK, out, seeds=1, base_overrides=overrides, jobs=1)
    written = json.loads((out / "experiment.json").read_text())["overrides"]
    assert written[:2] == TINY and all(isinstance(o, str) for o in written)
    assert [parse_override(o) for o in written[2:]] == overrides[2:]
