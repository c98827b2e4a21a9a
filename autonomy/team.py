"""Agents and the team round (docs/method.md §5–6).

A team step is one round: every UAV acts once — plan (IGd discounts by the footprints
of the neighbours in range), move, sense, update, communicate. How the UAVs' acts
interleave is the round's schedule (:class:`Rounds`):

- ``"sequential"`` (default): in an order shuffled afresh each round, each UAV in turn
  plans, moves, senses, updates and sends its news to every UAV in range of its new
  pose, each of which fuses it at once; a UAV acting later sees the new poses and the
  news of those before it.
- ``"synchronous"`` (the reference simulator's step): every UAV plans from the maps of
  the round's start, in a shuffled order (IGd discounts by the targets of those that
  already chose, as the reference's planner does); then every UAV, in UAV order, is
  photographed; then every map is updated; then every UAV that took a photo sends its
  news to every UAV in range of the new poses.

A round is a generator (:meth:`Team.round_steps`) that yields each photo request and
is sent the observation, so that how a photo is taken — at once offline, by flying in
flight, from a log in replay — stays outside; :mod:`autonomy.loop` runs the mission's
rounds.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Generator, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from autonomy.agent import Agent, AgentState
from autonomy.alignment import Misalignment
from autonomy.comm import CommGraph
from autonomy.fusion import FUSION_RULES, FusionParams
from autonomy.lattice import Pose
from autonomy.news import NewsBelief, NewsLog, build_news
from autonomy.params import check_settings, setting
from autonomy.sensor import Observation

__all__ = [
    "SCHEDULES",
    "SHARING_MODES",
    "Agent",
    "AgentState",
    "Photo",
    "PhotoRequest",
    "Rounds",
    "Sharing",
    "Team",
    "TeamSteps",
]

SHARING_MODES = ("none", "bs", "bm")
SCHEDULES = ("sequential", "synchronous")


@dataclass(frozen=True)
class Sharing:
    """Belief sharing of a team (docs/method.md §5).

    Parameters
    ----------
    mode : {"none", "bs", "bm"}
        No exchange; one news belief per UAV; one per (sender, receiver) pair.
    rule : str
        Fusion rule (:data:`autonomy.fusion.FUSION_RULES`).
    masked : bool
        Fuse only the cells the news carries (ours; off reproduces the paper).
    params : FusionParams
    """

    mode: str = setting("none", kind=str, choices=SHARING_MODES, help="belief sharing")
    rule: str = setting("bayes", kind=str, choices=tuple(FUSION_RULES), help="fusion rule")
    masked: bool = setting(False, kind=bool, help="fuse only the cells the news carries")
    params: FusionParams = field(default_factory=FusionParams)

    def __post_init__(self) -> None:
        check_settings(self)


@dataclass(frozen=True)
class Rounds:
    """How the UAVs' acts interleave within a round (docs/method.md §5.1).

    Parameters
    ----------
    schedule : {"sequential", "synchronous"}
        ``"sequential"``: in a shuffled order, each UAV in turn plans, flies, senses,
        updates and shares. ``"synchronous"`` (the reference simulator): all plan (in
        a shuffled order), then all sense (in UAV order), then all update, then all
        share.
    """

    schedule: str = setting(
        "sequential",
        kind=str,
        choices=SCHEDULES,
        help="round order: each UAV in turn plans, flies, senses and shares "
        "('sequential'), or all plan, then all sense, then all share ('synchronous', "
        "the reference simulator)",
    )

    def __post_init__(self) -> None:
        check_settings(self)


@dataclass(frozen=True)
class PhotoRequest:
    """The loop asks for a photo: UAV ``uav`` is to photograph from lattice ``pose``.

    Attributes
    ----------
    step : int
        Mission step (0: the first photo from the start pose).
    uav : int
    pose : Pose
        Where the planner sent it (the photo is taken from wherever it got to).
    """

    step: int
    uav: int
    pose: Pose


Photo = tuple[Observation | None, Pose]
"""The answer to a photo request: the observation, and the lattice pose it was taken
at (the requested one offline and in flight; the logged one in replay). No observation
means the UAV missed its turn (its link was lost in flight): it neither moves, nor
updates its map, nor shares."""

TeamSteps = Generator[PhotoRequest, Photo, list[AgentState]]


class Team:
    """The UAVs of a mission and the round that moves them.

    Parameters
    ----------
    agents : sequence of Agent
    rng : numpy.random.Generator
        Stream for the order of each round.
    comm : CommGraph, optional
        Needed for position sharing (IGd) and belief sharing.
    sharing : Sharing, optional
        Belief sharing; default none.
    rounds : Rounds, optional
        The round's schedule; default sequential.
    """

    def __init__(
        self,
        agents: Sequence[Agent],
        rng: np.random.Generator,
        *,
        comm: CommGraph | None = None,
        sharing: Sharing | None = None,
        rounds: Rounds | None = None,
    ) -> None:
        if not agents:
            raise ValueError("a team needs at least one agent")
        self.agents = list(agents)
        self.rng = rng
        self.comm = comm
        self.sharing = sharing or Sharing()
        self.rounds = rounds or Rounds()
        if self.sharing.mode != "none":
            if comm is None:
                raise ValueError("belief sharing needs a communication graph")
            for a in self.agents:
                a.news = NewsLog(per_receiver=self.sharing.mode == "bm")
        self.exchanges = 0
        self._alignment = Misalignment([a.mapper.belief for a in self.agents])
        for i, a in enumerate(self.agents):
            a.metrics.on_change(functools.partial(self._alignment.changed, of=i))

    def neighbours(self, agent: Agent) -> list[Agent]:
        """Teammates in communication range of ``agent``'s current position."""
        comm = self.comm
        if comm is None or len(self.agents) == 1:
            return []
        here = self._position(comm, agent)
        return [
            b
            for b in self.agents
            if b is not agent and comm.in_range(here, self._position(comm, b))
        ]

    def _planning_neighbours(self, agent: Agent, chosen: dict[int, Pose]) -> list[Pose]:
        """Synchronous rounds: the poses, for IGd, of the teammates in range of
        ``agent``'s current position, those that already chose this round
        (``chosen``, by UAV index) at their targets, the others where they are (the
        reference simulator's predicted states)."""
        comm = self.comm
        if comm is None or len(self.agents) == 1:
            return []
        here = self._position(comm, agent)
        poses = []
        for k, b in enumerate(self.agents):
            if b is agent:
                continue
            target = chosen.get(k)
            there = self._position(comm, b) if target is None else comm.lattice.to_metres(target)
            if comm.in_range(here, there):
                poses.append(b.pose if target is None else target)
        return poses

    @staticmethod
    def _position(comm: CommGraph, agent: Agent) -> tuple[float, float, float]:
        pos = agent.position_m()
        return comm.lattice.to_metres(agent.pose) if math.isnan(pos[0]) else pos

    def start_steps(self) -> TeamSteps:
        """Step 0: every UAV photographs from its start pose (and shares, if on).

        A generator: yields a :class:`PhotoRequest` per UAV, is sent its observation,
        returns the states."""
        for agent in self.agents:
            obs, reached = yield PhotoRequest(0, agent.uav_id, agent.pose)
            if obs is not None:
                agent.integrate(reached, obs)
        for agent in self.agents:
            self._share(agent)
        return self.states()

    def round_steps(self, step: int) -> TeamSteps:
        """One round as a generator (see :meth:`start_steps`). Sequential: in a freshly
        shuffled order each UAV plans, asks for the photo from its target, updates,
        shares. Synchronous: see :meth:`_synchronous_round`."""
        order = self.rng.permutation(len(self.agents)) if len(self.agents) > 1 else (0,)
        if self.rounds.schedule == "synchronous":
            return (yield from self._synchronous_round(step, order))
        for i in order:
            agent = self.agents[int(i)]
            target = agent.decide([b.pose for b in self.neighbours(agent)])
            obs, reached = yield PhotoRequest(step, agent.uav_id, target)
            if obs is None:  # the UAV missed its turn: no photo, no move, no news
                continue
            agent.integrate(reached, obs)
            self._share(agent)
        return self.states()

    def _synchronous_round(self, step: int, order: Iterable[int]) -> TeamSteps:
        """The reference simulator's step: every UAV plans from the maps of the round's
        start, in ``order`` (IGd: :meth:`_planning_neighbours`); then each UAV, in UAV
        order, asks for its photo; then every map is updated; then every UAV that got a
        photo sends its news to every UAV in range of the new poses, in UAV order. A
        UAV that gets no photo keeps its pose and map and sends nothing (it may still
        receive)."""
        chosen: dict[int, Pose] = {}
        for i in order:
            k = int(i)
            agent = self.agents[k]
            chosen[k] = agent.decide(self._planning_neighbours(agent, chosen))
        photos: list[tuple[Agent, Photo]] = []
        for k, agent in enumerate(self.agents):
            answer = yield PhotoRequest(step, agent.uav_id, chosen[k])
            photos.append((agent, answer))
        sensed = [(agent, obs, reached) for agent, (obs, reached) in photos if obs is not None]
        for agent, obs, reached in sensed:
            agent.integrate(reached, obs)
        for agent, _, _ in sensed:
            self._share(agent)
        return self.states()

    def relocate(self, uav: int, pose: Pose) -> None:
        """UAV ``uav`` is at lattice ``pose`` (it rejoins after missing turns): its
        next plan starts there; its map and news are unchanged.

        Raises
        ------
        ValueError
            No such UAV.
        """
        if not 0 <= uav < len(self.agents):
            raise ValueError(f"relocate: no UAV {uav} in a team of {len(self.agents)}")
        self.agents[uav].pose = pose

    def _share(self, sender: Agent) -> None:
        """The sender gives its news to every UAV in range; they fuse it."""
        if sender.news is None:
            return
        receivers = self.neighbours(sender)
        if not receivers:
            return
        altitude = sender.position_m()[2]
        cache: dict[int, NewsBelief | None] = {}
        for receiver in receivers:
            pending = sender.news.pending(receiver.uav_id)
            key = len(pending)
            if key not in cache:  # BS sends one news map to all receivers
                cache[key] = build_news(
                    pending,
                    sensor=sender.mapper.sensor,
                    config=sender.mapper.config,
                    sender=sender.uav_id,
                    sender_altitude_m=altitude,
                )
            news = cache[key]
            if self.sharing.mode == "bm":
                sender.news.mark_sent(receiver.uav_id)
            if news is None:
                continue
            region, newly = receiver.mapper.fuse(
                news,
                self.sharing.rule,
                masked=self.sharing.masked,
                params=self.sharing.params,
                local_altitude_m=receiver.position_m()[2],
            )
            receiver.metrics.refresh(*region, newly_observed=newly)
            self.exchanges += 1
        if self.sharing.mode == "bs":
            sender.news.mark_sent_to_all()
        else:
            sender.news.prune_for([b.uav_id for b in self.agents if b is not sender])

    def states(self) -> list[AgentState]:
        return [a.state() for a in self.agents]

    def misalignment(self) -> float:
        return self._alignment.value
