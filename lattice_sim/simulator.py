"""The offline simulator: the team's decision loop with poses reached at once.

The loop itself is :meth:`autonomy.team.Team.round`; this module only supplies the
``sense`` callable (the commanded lattice pose is the pose reached, and the virtual
camera photographs the ground truth from it) and times the decision loop apart from
whatever the caller does with each step's results.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from autonomy.lattice import Lattice, Pose
from autonomy.sensor import Observation
from autonomy.team import AgentState, Team
from lattice_sim.camera import VirtualCamera

__all__ = ["SimulationResult", "simulate"]

StepCallback = Callable[[int, list[AgentState]], None]


@dataclass(frozen=True)
class SimulationResult:
    """How a simulation ended.

    Attributes
    ----------
    steps : int
        Decision steps (rounds) completed after step 0.
    loop_s : float
        Time spent in the decision loop (plan, sense, update), excluding the callback.
    """

    steps: int
    loop_s: float

    @property
    def ms_per_step(self) -> float:
        return 1e3 * self.loop_s / max(self.steps, 1)


def simulate(
    team: Team,
    camera: VirtualCamera,
    lattice: Lattice,
    steps: int,
    *,
    camera_rngs: Sequence[np.random.Generator],
    on_step: StepCallback | None = None,
) -> SimulationResult:
    """Run step 0 (the first photo) and ``steps`` team rounds.

    Parameters
    ----------
    team : Team
    camera : VirtualCamera
    lattice : Lattice
    steps : int
        Decision steps after step 0.
    camera_rngs : sequence of Generator
        One noise stream per UAV (indexed by ``uav_id``), so that one UAV's photos
        do not depend on how many others fly.
    on_step : callable, optional
        ``on_step(step, states)`` after every step, untimed (file output goes here).
        An exception from it, or KeyboardInterrupt, ends the run after that step.
    """

    def sense(uav_id: int, pose: Pose) -> Observation:
        return camera.observe(*lattice.to_metres(pose), rng=camera_rngs[uav_id])

    t0 = time.perf_counter()
    states = team.start(sense)
    loop_s = time.perf_counter() - t0
    if on_step is not None:
        on_step(0, states)
    done = 0
    for step in range(1, steps + 1):
        t0 = time.perf_counter()
        states = team.round(sense)
        loop_s += time.perf_counter() - t0
        done = step
        if on_step is not None:
            on_step(step, states)
    return SimulationResult(done, loop_s)
