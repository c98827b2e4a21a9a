"""``uavsense experiment``: what the command line runs and prints."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from missions.config import MissionError, Override, parse_override
from missions.experiments import (
    RunResult,
    find_experiment,
    is_experiment_file,
    load_experiment,
    run_experiment,
    run_spec,
)
from missions.progress import StepProgress
from missions.signals import StopSignals

__all__ = ["experiment"]


def _overrides(args: argparse.Namespace) -> list[Override]:
    return [parse_override(s) for s in (args.set or [])]


def _scheduler(args: argparse.Namespace) -> str | None:
    return "local" if args.dask == "local" else args.scheduler


def experiment(args: argparse.Namespace, stop: StopSignals) -> int:
    path = find_experiment(args.config)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) if args.out else Path("runs") / f"experiment-{path.stem}-{stamp}"
    if args.resume and not args.out:
        raise MissionError("--resume: give the --out folder of the experiment to continue")
    bar = StepProgress(path.stem, unit="run")

    def progress(result: RunResult, done: int, total: int) -> None:
        bar(done, total)

    t0 = time.perf_counter()
    try:
        if not is_experiment_file(path):
            overrides = _overrides(args)
            if args.seed is not None:
                overrides.append(("mission.seed", args.seed))
            table = run_experiment(
                path,
                out,
                vary=args.vary or [],
                seeds=args.seeds or 5,
                base_overrides=overrides,
                jobs=args.workers,
                scheduler=_scheduler(args),
                plots=args.plots,
                overwrite=args.overwrite,
                resume=args.resume,
                progress=progress,
                stop=stop,
            )
            bar.close()
            print(f"mean over {args.seeds or 5} seeds:")
            print((out / "table.md").read_text(encoding="utf-8").rstrip())
            print(f"tables: {out / 'table.csv'}, {out / 'runs.csv'}")
            return 0 if table else 1
        if args.vary:
            raise MissionError(
                f"--vary with experiment {path.stem}: an experiment file has its own grid; "
                "add a [[grid]] vary key to it, or give a mission file"
            )
        spec = load_experiment(path)
        rows = run_spec(
            spec,
            out,
            seeds=args.seeds,
            first_seed=args.seed,
            base_overrides=_overrides(args),
            workers=args.workers,
            scheduler=_scheduler(args),
            plots=args.plots,
            overwrite=args.overwrite,
            resume=args.resume,
            report=not args.no_report,
            progress=progress,
            stop=stop,
        )
    finally:
        bar.close()
    runs = sum(len(r) for r in rows.values())
    print(f"{spec.name}: {runs} runs in {time.perf_counter() - t0:.1f} s, in {out}")
    for name in rows:
        print(f"  {name or spec.name}: {out / name / 'table.md'}")
    if not args.no_report:
        print(f"report: {out / 'REPORT.md'}")
    return 0
