"""One UAV of a team: its pose, belief map, planner, random stream and news log
(docs/method.md §5), and the state a step records of it."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from autonomy.lattice import Pose
from autonomy.mapping import Mapper
from autonomy.news import NewsLog
from autonomy.planners import Planner
from autonomy.running_metrics import RunningMetrics
from autonomy.scratch import Scratch
from autonomy.sensor import Observation

__all__ = ["Agent", "AgentState"]


@dataclass(frozen=True)
class AgentState:
    """One UAV after a step: what ``metrics.csv`` records."""

    uav: int
    pose: Pose
    north_m: float
    east_m: float
    altitude_m: float
    entropy: float
    mse: float
    coverage: float


class Agent:
    """One UAV: its pose, belief map, planner, random stream and news log.

    Parameters
    ----------
    uav_id : int
    pose : Pose
        Start pose.
    mapper : Mapper
    planner : Planner
    rng : numpy.random.Generator
        The agent's own stream (tie-breaking, random actions).
    truth : ndarray, shape (cells, cells), optional
        Ground truth for the MSE metric (simulation only).
    scratch : Scratch, optional
        Work arrays for the metrics, shared with the other UAVs of the mission.
    """

    def __init__(
        self,
        uav_id: int,
        pose: Pose,
        mapper: Mapper,
        planner: Planner,
        rng: np.random.Generator,
        truth: np.ndarray | None = None,
        *,
        scratch: Scratch | None = None,
    ) -> None:
        self.uav_id = uav_id
        self.pose = pose
        self.mapper = mapper
        self.planner = planner
        self.rng = rng
        self.metrics = RunningMetrics(mapper.belief, mapper.observed, truth, scratch=scratch)
        self.last_observation: Observation | None = None
        self.news: NewsLog | None = None

    def decide(self, neighbours: Sequence[Pose] = ()) -> Pose:
        """The next lattice pose the planner wants."""
        action = self.planner.plan(
            self.mapper.belief, self.pose, rng=self.rng, neighbours=neighbours
        )
        return self.pose.moved(action)

    def integrate(self, pose: Pose, obs: Observation) -> None:
        """Record the pose reached and fold its observation into the map (and news)."""
        self.pose = pose
        newly = int(obs.z.size - np.count_nonzero(self.mapper.observed[obs.rows, obs.cols]))
        rows, cols = self.mapper.integrate(obs)
        self.metrics.refresh(rows, cols, newly_observed=newly)
        self.last_observation = obs
        if self.news is not None:
            self.news.append(obs)

    def position_m(self) -> tuple[float, float, float]:
        """Where the last photo was taken from (NaN before the first)."""
        obs = self.last_observation
        if obs is None:
            return (math.nan,) * 3
        return obs.north_m, obs.east_m, obs.altitude_m

    def state(self) -> AgentState:
        north, east, alt = self.position_m()
        return AgentState(
            self.uav_id,
            self.pose,
            north,
            east,
            alt,
            self.metrics.entropy,
            self.metrics.mse,
            self.metrics.coverage,
        )
