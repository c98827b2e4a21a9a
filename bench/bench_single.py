"""Benchmark: one UAV, 300 steps, 400 × 400 cells, IG planner, biased weights.

Prints ms/step and total decision-loop time (plan, photo, update, metrics; no file
output) for reference mode at FoV 30° and 60°, evidence mode and per-cell Bayes, the
peak memory of each, and evidence mode's time over reference mode's.

    python bench/bench_single.py            # pinned to one core
    python bench/bench_single.py --repeat 5 --steps 300

Targets (issue 16): reference ≤ 0.1 s per 300-step mission at FoV 30°, ≤ 0.3 s at
60°; evidence ≤ 3× reference. Where each part's time goes: bench/bench_hotpaths.py.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
import tracemalloc

from lattice_sim.simulator import simulate
from missions.build import build_world
from missions.config import parse_mission

REFERENCE = {"lbp": "reference", "weights": "biased"}
# name: (mapping, FoV in degrees)
MODES = {
    "reference (biased, 1 iteration)": (REFERENCE, 30.0),
    "reference, FoV 60°": (REFERENCE, 60.0),
    "evidence (biased, converged)": (
        {"lbp": "evidence", "weights": "biased", "region": "margin"},
        30.0,
    ),
    "none (per-cell Bayes)": ({"lbp": "none", "weights": "equal"}, 30.0),
}


def run_once(mode: tuple[dict, float], steps: int, seed: int, planner: str) -> tuple[float, float]:
    mapping, fov_deg = mode
    cfg = parse_mission(
        {
            "mission": {"steps": steps, "seed": seed},
            "mapping": mapping,
            "planner": {"kind": planner},
            "sensor": {"fov_deg": fov_deg},
        }
    )
    world = build_world(cfg)
    t0 = time.perf_counter()
    res = simulate(
        world.team, world.camera, world.lattice, steps, camera_rngs=world.streams.cameras
    )
    wall = time.perf_counter() - t0
    return res.loop_s, wall


def peak_mib(mode: tuple[dict, float], steps: int, planner: str) -> float:
    tracemalloc.start()
    run_once(mode, steps, 0, planner)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--repeat", type=int, default=5, help="runs (seeds) per mode")
    p.add_argument("--planner", default="ig", choices=("ig", "sweep", "random"))
    p.add_argument("--all-cores", action="store_true", help="do not pin to one core")
    args = p.parse_args()
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(
        f"{args.steps}-step single-UAV mission, 400x400 cells, planner {args.planner}, "
        f"{args.repeat} seeds, {'all cores' if args.all_cores else 'one core'}"
    )
    print(f"{'mode':34s} {'ms/step':>8s} {'total s':>8s} {'min s':>7s} {'peak MiB':>9s}")
    means = {}
    for name, mode in MODES.items():
        run_once(mode, 5, 99, args.planner)  # warm caches and imports
        loops = [run_once(mode, args.steps, seed, args.planner)[0] for seed in range(args.repeat)]
        means[name] = mean = statistics.mean(loops)
        print(
            f"{name:34s} {1e3 * mean / args.steps:8.3f} {mean:8.3f} {min(loops):7.3f} "
            f"{peak_mib(mode, args.steps, args.planner):9.1f}"
        )
    ratio = means["evidence (biased, converged)"] / means["reference (biased, 1 iteration)"]
    print(f"evidence / reference (FoV 30°): {ratio:.1f}×")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process max RSS: {rss:.0f} MiB (includes the interpreter and imports)")


if __name__ == "__main__":
    main()
