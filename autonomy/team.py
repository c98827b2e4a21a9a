"""Agents and the team round (SPEC.md §5–6; ARCHITECTURE.md "Data flow").

One :class:`Team` runs the decision loop in every mode: offline, in flight and in
replay the code is the same; only the ``sense`` callable differs. ``sense(uav_id,
target)`` brings UAV ``uav_id`` to the lattice pose ``target`` (at once, offline; by
flying there, in flight) and returns the :class:`~autonomy.sensor.Observation` taken
from the pose actually reached.

A team step is one round: every UAV acts once (plan, move, sense, update), in an
order shuffled afresh each round, so a UAV acting later sees the poses of those
before it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from autonomy.belief import RunningMetrics, misalignment
from autonomy.lattice import Pose
from autonomy.mapping import BeliefMapper
from autonomy.planners import Planner
from autonomy.sensor import Observation

__all__ = ["Agent", "AgentState", "Sense", "Team"]

Sense = Callable[[int, Pose], Observation]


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
    """One UAV: its pose, belief map, planner and random stream.

    Parameters
    ----------
    uav_id : int
    pose : Pose
        Start pose.
    mapper : BeliefMapper
    planner : Planner
    rng : numpy.random.Generator
        The agent's own stream (tie-breaking, random actions).
    truth : ndarray, shape (cells, cells), optional
        Ground truth for the MSE metric (simulation only).
    """

    def __init__(
        self,
        uav_id: int,
        pose: Pose,
        mapper: BeliefMapper,
        planner: Planner,
        rng: np.random.Generator,
        truth: np.ndarray | None = None,
    ) -> None:
        self.uav_id = uav_id
        self.pose = pose
        self.mapper = mapper
        self.planner = planner
        self.rng = rng
        self.metrics = RunningMetrics(mapper.belief, mapper.observed, truth)
        self.last_observation: Observation | None = None

    def decide(self) -> Pose:
        """The next lattice pose the planner wants."""
        action = self.planner.plan(self.mapper.belief, self.pose, rng=self.rng)
        return self.pose.moved(action)

    def integrate(self, pose: Pose, obs: Observation) -> None:
        """Record the pose reached and fold its observation into the map."""
        self.pose = pose
        newly = int(obs.z.size - np.count_nonzero(self.mapper.observed[obs.rows, obs.cols]))
        rows, cols = self.mapper.integrate(obs)
        self.metrics.refresh(rows, cols, newly_observed=newly)
        self.last_observation = obs

    def state(self) -> AgentState:
        obs = self.last_observation
        north, east, alt = (
            (np.nan,) * 3 if obs is None else (obs.north_m, obs.east_m, obs.altitude_m)
        )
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


class Team:
    """The UAVs of a mission and the round that moves them.

    Parameters
    ----------
    agents : sequence of Agent
    rng : numpy.random.Generator
        Stream for the order of each round.
    """

    def __init__(self, agents: Sequence[Agent], rng: np.random.Generator) -> None:
        if not agents:
            raise ValueError("a team needs at least one agent")
        self.agents = list(agents)
        self.rng = rng

    def start(self, sense: Sense) -> list[AgentState]:
        """Step 0: every UAV observes from its start pose."""
        for agent in self.agents:
            agent.integrate(agent.pose, sense(agent.uav_id, agent.pose))
        return self.states()

    def round(self, sense: Sense) -> list[AgentState]:
        """One decision step of the whole team, in a freshly shuffled order."""
        order = self.rng.permutation(len(self.agents)) if len(self.agents) > 1 else (0,)
        for i in order:
            agent = self.agents[int(i)]
            target = agent.decide()
            agent.integrate(target, sense(agent.uav_id, target))
        return self.states()

    def states(self) -> list[AgentState]:
        return [a.state() for a in self.agents]

    def misalignment(self) -> float:
        return misalignment([a.mapper.belief for a in self.agents])
