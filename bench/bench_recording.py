"""Benchmark: what recording ``belief_steps.bin`` costs a ``sim`` run, and its size.

For each mission, runs ``run_sim`` into a fresh folder, alternately with the recording
and with a writer that does nothing, and prints the median run and loop times of
both, the time spent in the writer's ``step`` (timed around each call: the copies;
the writer's thread does the rest), and the file's size.

    python bench/bench_recording.py            # on every core, as `uavsense sim` runs
    python bench/bench_recording.py --repeat 5 --pin

Targets (issue 14): ``sim`` without ``--view`` pays nothing measurable for the
recording; a 300-round 4-UAV mission's file is tens of MB at most.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from missions import belief_steps, run_folder
from missions.config import parse_mission
from missions.sim import run_sim

_TEAM = {
    "mission": {"steps": 300},
    "team": {"uavs": 4, "start": "random", "sharing": "bm", "comm_range_m": 25.0},
}
MISSIONS: dict[str, dict] = {
    "1 UAV, 300 steps, FoV 30°": {"mission": {"steps": 300}},
    "1 UAV, 300 steps, FoV 60°": {"mission": {"steps": 300}, "sensor": {"fov_deg": 60}},
    "4 UAVs BM Bayes, 300 rounds": _TEAM,
    "4 UAVs BM weighted, 300 rounds": _TEAM | {"team": _TEAM["team"] | {"fusion": "weighted"}},
}


class _Nothing:
    """A writer that records nothing: the baseline."""

    def __init__(self, *args: object) -> None:
        pass

    def step(self, step: int, agents: object) -> None:
        pass

    def close(self) -> None:
        pass


class _Timed:
    """Wraps BeliefStepsWriter.step with a timer."""

    def __init__(self) -> None:
        self.spent_s = 0.0
        self.original = belief_steps.BeliefStepsWriter.step

    def __enter__(self) -> _Timed:
        original = self.original

        def step(writer, step, agents):  # type: ignore[no-untyped-def]
            t0 = time.perf_counter()
            original(writer, step, agents)
            self.spent_s += time.perf_counter() - t0

        belief_steps.BeliefStepsWriter.step = step  # type: ignore[method-assign]
        return self

    def __exit__(self, *exc: object) -> None:
        belief_steps.BeliefStepsWriter.step = self.original  # type: ignore[method-assign]


def run_once(mission: dict, record: bool) -> tuple[float, float, float, int]:
    cfg = parse_mission(mission)
    real = run_folder.BeliefStepsWriter
    if not record:
        run_folder.BeliefStepsWriter = _Nothing  # type: ignore[assignment,misc]
    try:
        with tempfile.TemporaryDirectory() as tmp, _Timed() as timed:
            out = Path(tmp) / "run"
            t0 = time.perf_counter()
            summary = run_sim(cfg, out, plots=False)
            wall = time.perf_counter() - t0
            path = out / belief_steps.FILE_NAME
            size = path.stat().st_size if record else 0
    finally:
        run_folder.BeliefStepsWriter = real  # type: ignore[misc]
    return wall, summary["loop_s"], timed.spent_s, size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--pin", action="store_true", help="pin to one core (the writer's thread then shares it)"
    )
    args = ap.parse_args()
    if args.pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    print(
        f"{'mission':32s} {'run s':>15s} {'loop s':>15s} {'step() s':>9s} {'file MB':>8s}\n"
        f"{'':32s} {'without   with':>15s} {'without   with':>15s}"
    )
    for name, mission in MISSIONS.items():
        with_, without = [], []
        for _ in range(args.repeat):  # alternated: the machine's speed drifts
            without.append(run_once(mission, record=False))
            with_.append(run_once(mission, record=True))

        def med(runs: list[tuple[float, float, float, int]], i: int) -> float:
            return statistics.median(r[i] for r in runs)

        print(
            f"{name:32s} {med(without, 0):7.3f} {med(with_, 0):7.3f} "
            f"{med(without, 1):7.3f} {med(with_, 1):7.3f} {med(with_, 2):9.4f} "
            f"{with_[0][3] / 1e6:8.2f}"
        )


if __name__ == "__main__":
    main()
