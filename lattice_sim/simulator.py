"""The offline simulator: the mission's decision loop with poses reached at once.

The loop is :class:`autonomy.loop.Mission`; offline a photo request is answered at
once: the commanded lattice pose is the pose reached, and the virtual camera
photographs the ground truth from it. :func:`simulate` also times the decision loop
apart from whatever the caller does with each step's results.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from autonomy.lattice import Lattice
from autonomy.loop import StepDone, run_mission
from autonomy.sensor import Observation
from autonomy.team import PhotoRequest, Team
from lattice_sim.camera import VirtualCamera

__all__ = ["SimulationResult", "simulate", "virtual_sense"]


@dataclass(frozen=True)
class SimulationResult:
    """How a simulation ended.

    Attributes
    ----------
    steps : int
        Decision steps (rounds) completed after step 0.
    loop_s : float
        Time spent in the decision loop (plan, sense, update, metrics), excluding the
        callback.
    """

    steps: int
    loop_s: float

    @property
    def ms_per_step(self) -> float:
        return 1e3 * self.loop_s / max(self.steps, 1)


def virtual_sense(
    camera: VirtualCamera, lattice: Lattice, camera_rngs: Sequence[np.random.Generator]
) -> Callable[[PhotoRequest], Observation]:
    """Answer a photo request offline: the photo from the commanded lattice pose,
    with UAV ``uav``'s own noise stream ``camera_rngs[uav]``."""

    def sense(request: PhotoRequest) -> Observation:
        pose_m = lattice.to_metres(request.pose)
        return camera.observe(*pose_m, rng=camera_rngs[request.uav])

    return sense


def simulate(
    team: Team,
    camera: VirtualCamera,
    lattice: Lattice,
    steps: int,
    *,
    camera_rngs: Sequence[np.random.Generator],
    on_step: Callable[[StepDone], None] | None = None,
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
        ``on_step(done)`` after every step, untimed (file output goes here). An
        exception from it, or KeyboardInterrupt, ends the run after that step.
    """
    outside_s = 0.0
    done = 0

    def timed_on_step(item: StepDone) -> None:
        nonlocal outside_s, done
        t0 = time.perf_counter()
        done = item.step
        try:
            if on_step is not None:
                on_step(item)
        finally:
            outside_s += time.perf_counter() - t0

    t_start = time.perf_counter()
    run_mission(team, steps, virtual_sense(camera, lattice, camera_rngs), timed_on_step)
    return SimulationResult(done, time.perf_counter() - t_start - outside_s)
