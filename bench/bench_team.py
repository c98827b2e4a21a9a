"""Benchmark: a team of N UAVs, BM sharing, Bayes fusion, 300 rounds, 400 × 400 cells.

Real-terrain team mission (the shipped image, FoV 30°, IG, reference mode with equal
weights, Euclidean range 25 m). Prints ms/round and the 300-round decision-loop
time (mean and best over seeds; this machine's speed varies ±20 % between runs),
the number of exchanges, and the peak traced memory for each N.

    python bench/bench_team.py                 # N = 4, 8, 16, pinned to one core
    python bench/bench_team.py --uavs 4 8 --repeat 5

Targets: N = 4 ≤ 1.5 s, N = 8 ≤ 3.5 s per 300 rounds (issue 3); N = 8 ≤ 2 s,
N = 16 ≤ 6 s (issue 16). Where each part's time goes: bench/bench_hotpaths.py.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tracemalloc
from pathlib import Path

from lattice_sim.simulator import simulate
from missions.build import build_world
from missions.config import load_mission

MISSION = Path(__file__).parents[1] / "missions" / "configs" / "table2-real-team.toml"


def run_once(uavs: int, steps: int, seed: int, sharing: str) -> tuple[float, int]:
    cfg = load_mission(
        MISSION,
        [
            f"team.uavs={uavs}",
            f"mission.steps={steps}",
            f"mission.seed={seed}",
            f"team.sharing={sharing}",
            "team.fusion=bayes",
            "planner.kind=ig",
        ],
    )
    world = build_world(cfg)
    res = simulate(
        world.team, world.camera, world.lattice, steps, camera_rngs=world.streams.cameras
    )
    return res.loop_s, world.team.exchanges


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--uavs", type=int, nargs="+", default=[4, 8, 16])
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--repeat", type=int, default=3, help="seeds per N")
    p.add_argument("--sharing", default="bm", choices=("none", "bs", "bm"))
    p.add_argument("--all-cores", action="store_true")
    args = p.parse_args()
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(
        f"{args.steps} rounds, 400x400 cells, sharing {args.sharing}, Bayes fusion, "
        f"{args.repeat} seeds, {'all cores' if args.all_cores else 'one core'}"
    )
    print(
        f"{'UAVs':>4s} {'ms/round':>9s} {'mean s':>7s} {'best s':>7s} {'exchanges':>9s} "
        f"{'peak MiB':>9s}"
    )
    for n in args.uavs:
        run_once(n, 3, 99, args.sharing)
        runs = [run_once(n, args.steps, seed, args.sharing) for seed in range(args.repeat)]
        loops = [r[0] for r in runs]
        tracemalloc.start()
        run_once(n, args.steps, 0, args.sharing)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        mean = statistics.mean(loops)
        print(
            f"{n:4d} {1e3 * mean / args.steps:9.2f} {mean:7.3f} {min(loops):7.3f} "
            f"{statistics.mean(r[1] for r in runs):9.0f} {peak / 2**20:9.1f}"
        )


if __name__ == "__main__":
    main()
