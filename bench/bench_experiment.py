"""Benchmark: a whole experiment (default ``all``), and where its time goes.

Runs ``uavsense experiment NAME --seeds N`` into a temporary folder (or reads a
finished one with ``--from DIR``) and prints the wall time, then each part's
decision-loop time summed over its runs (from every run's ``summary.json``): per
included experiment, and Table II split by fusion family, with its share; and the
time outside the loops (start-up, files, the report).

    python bench/bench_experiment.py                       # all, 10 seeds, local processes
    python bench/bench_experiment.py --seeds 2 --dask      # on a Dask LocalCluster
    python bench/bench_experiment.py --from runs/paper     # analyse a finished run

Target (issue 13): ``all --seeds 10`` ≤ 10 min on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from autonomy.fusion import IDENTITY_AT_HALF
from missions.experiments import load_experiment, plan_runs, run_spec


def _part(experiment: str, condition: str) -> str:
    if experiment != "table2" or "fusion-" not in condition:
        return experiment
    rule = condition.rsplit("fusion-", 1)[1]
    # The Bayes family leaves a cell unchanged under news of 0.5; the others average.
    return "table2, Bayes family" if rule in IDENTITY_AT_HALF else "table2, averaging rules"


def _breakdown(name: str, out: Path, wall_s: float | None, workers: int) -> None:
    tasks = plan_runs(load_experiment(name), seeds=_seeds(out))
    loop: dict[str, float] = defaultdict(float)
    runs: dict[str, int] = defaultdict(int)
    outside = 0.0
    for task in tasks:
        path = out / task.run_dir / "summary.json"
        if not path.is_file():
            continue
        summary = json.loads(path.read_text())
        # A single experiment's tasks carry no experiment name: it is ``name``.
        part = _part(task.experiment or name, task.condition)
        loop[part] += summary["loop_s"]
        runs[part] += 1
        outside += summary["wall_s"] - summary["loop_s"]
    total = sum(loop.values())
    if wall_s is not None:
        print(f"{name}: {sum(runs.values())} runs in {wall_s:.0f} s wall on {workers} workers")
    print(f"{'part':<26} {'runs':>5} {'loop core-s':>12} {'s/run':>7} {'share':>6}")
    for part in sorted(loop, key=lambda p: -loop[p]):
        print(
            f"{part:<26} {runs[part]:>5} {loop[part]:>12.0f} "
            f"{loop[part] / runs[part]:>7.2f} {100 * loop[part] / total:>5.0f}%"
        )
    print(f"{'outside the loops':<26} {'':>5} {outside:>12.0f} (start-up and files of each run)")
    if wall_s is not None:
        idle = wall_s * workers - total - outside
        print(f"{'the rest':<26} {'':>5} {idle:>12.0f} (dispatch, tables, report, idle)")


def _seeds(out: Path) -> int | None:
    asked = json.loads((out / "experiment.json").read_text())["seeds"]
    return asked if isinstance(asked, int) else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("name", nargs="?", default="all")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dask", action="store_true", help="on a Dask LocalCluster")
    ap.add_argument("--from", dest="source", type=Path, help="a finished experiment folder")
    args = ap.parse_args()
    if args.source is not None:
        _breakdown(args.name, args.source, None, args.workers)
        return
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / args.name
        t0 = time.perf_counter()
        run_spec(
            load_experiment(args.name),
            out,
            seeds=args.seeds,
            workers=args.workers,
            scheduler="local" if args.dask else None,
        )
        _breakdown(args.name, out, time.perf_counter() - t0, args.workers)


if __name__ == "__main__":
    main()
