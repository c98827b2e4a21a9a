"""Benchmark: what recording ``belief_steps.bin`` costs a ``sim`` run, and its size.

For each mission, runs ``run_sim`` into a fresh folder, alternately with the recording
and without it (``record_beliefs=False``, as an experiment's runs), and prints the
median run and loop times of both, the spread of the run times (the difference
between their quartiles: this machine's noise, against which the difference of the
medians is to be read), the time spent in the writer's ``step`` (timed around each
call: taking the byte changes; the recording process does the rest), and the file's
size.

    python bench/bench_recording.py            # on every core, as `uavsense sim` runs
    python bench/bench_recording.py --repeat 5 --pin
    python bench/bench_recording.py --command  # the whole `uavsense sim` command

``--command`` times the command as a user runs it, process start to exit (plots
included; ``--no-plots`` adds that flag), each run in a fresh process, alternately
with the recording and without it, and prints the medians and the spread (the
difference between the quartiles) of both.

Targets (issue 14): ``sim`` without ``--view`` pays nothing measurable for the
recording; a 300-round 4-UAV mission's file is tens of MB at most.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import tomli_w

from missions import belief_steps, belief_writer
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


class _Timed:
    """Wraps BeliefStepsWriter.step with a timer."""

    def __init__(self) -> None:
        self.spent_s = 0.0
        self.original = belief_writer.BeliefStepsWriter.step

    def __enter__(self) -> _Timed:
        original = self.original

        def step(writer, step, agents):  # type: ignore[no-untyped-def]
            t0 = time.perf_counter()
            original(writer, step, agents)
            self.spent_s += time.perf_counter() - t0

        belief_writer.BeliefStepsWriter.step = step  # type: ignore[method-assign]
        return self

    def __exit__(self, *exc: object) -> None:
        belief_writer.BeliefStepsWriter.step = self.original  # type: ignore[method-assign]


def run_once(mission: dict, record: bool) -> tuple[float, float, float, int]:
    cfg = parse_mission(mission)
    with tempfile.TemporaryDirectory() as tmp, _Timed() as timed:
        out = Path(tmp) / "run"
        t0 = time.perf_counter()
        summary = run_sim(cfg, out, plots=False, record_beliefs=record)
        wall = time.perf_counter() - t0
        path = out / belief_steps.FILE_NAME
        size = path.stat().st_size if record else 0
    return wall, summary["loop_s"], timed.spent_s, size


# `uavsense sim` itself, its run_sim told to record or not (the same start-up for both).
_LAUNCH = """import sys, missions.sim as s
run, record = s.run_sim, sys.argv.pop(1) == "record"
s.run_sim = lambda *a, **k: run(*a, **{**k, "record_beliefs": record})
from missions.cli import main
sys.exit(main(sys.argv[1:]))"""


def command_once(mission_file: Path, record: bool, extra: list[str]) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, "-c", _LAUNCH, "record" if record else "no",
                "sim", str(mission_file), "--out", str(Path(tmp) / "run"), *extra]  # fmt: skip
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def commands(repeat: int, extra: list[str]) -> None:
    print(f"{'uavsense sim ' + ' '.join(extra):32s} {'median s':>17s} {'quartile spread s':>19s}")
    print(f"{'':32s} {'without    with':>17s} {'without    with':>19s}")
    for name, mission in MISSIONS.items():
        with tempfile.TemporaryDirectory() as tmp:
            mission_file = Path(tmp) / "mission.toml"
            mission_file.write_text(tomli_w.dumps(mission))
            with_, without = [], []
            for _ in range(repeat):  # alternated: the machine's speed drifts
                without.append(command_once(mission_file, False, extra))
                with_.append(command_once(mission_file, True, extra))

        print(
            f"{name:32s} {statistics.median(without):8.3f} {statistics.median(with_):8.3f} "
            f"{_spread(without):9.3f} {_spread(with_):9.3f}"
        )


def _spread(xs: list[float]) -> float:
    """The difference between the quartiles (0 for fewer than two values)."""
    if len(xs) < 2:
        return 0.0
    q = statistics.quantiles(xs, n=4)
    return q[2] - q[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--pin", action="store_true", help="pin to one core (the recording process then shares it)"
    )
    ap.add_argument("--command", action="store_true", help="time the whole uavsense sim command")
    ap.add_argument("--no-plots", action="store_true", help="with --command: sim --no-plots")
    args = ap.parse_args()
    if args.pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    if args.command:
        commands(args.repeat, ["--no-plots"] if args.no_plots else [])
        return
    print(
        f"{'mission':32s} {'run s':>15s} {'spread s':>15s} {'loop s':>15s} {'step() s':>9s} "
        f"{'file MB':>8s}\n{'':32s} {'without   with':>15s} {'without   with':>15s} "
        f"{'without   with':>15s}"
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
            f"{_spread([r[0] for r in without]):7.3f} {_spread([r[0] for r in with_]):7.3f} "
            f"{med(without, 1):7.3f} {med(with_, 1):7.3f} {med(with_, 2):9.4f} "
            f"{with_[0][3] / 1e6:8.2f}"
        )


if __name__ == "__main__":
    main()
