"""The decision loop of a mission: the one loop that ``sim``, ``fly`` and ``replay`` run.

:class:`Mission` runs step 0 (every UAV's first photo, from its start pose) and then
``steps`` team rounds (:meth:`autonomy.team.Team.round_steps`). Iterating over it
gives, in order, each :class:`~autonomy.team.PhotoRequest` — which the caller answers
with :meth:`Mission.answer` before asking for the next item — and a :class:`StepDone`
after every step. The modes differ only in how a request is answered: offline the
virtual camera photographs the lattice pose at once, in flight the vehicle flies there
and the camera photographs the pose its telemetry reports, in replay the pose comes
from a log. The loop itself has no clock and no I/O, and can be driven synchronously
(:func:`run_mission`) or from a coroutine that awaits each photo::

    mission = Mission(team, steps)
    for item in mission:
        if isinstance(item, PhotoRequest):
            mission.answer(await fly_and_photograph(item))
        else:
            write_rows(item)
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterator
from dataclasses import dataclass

from autonomy.lattice import Pose
from autonomy.sensor import Observation
from autonomy.team import AgentState, Photo, PhotoRequest, Team, TeamSteps

__all__ = ["Mission", "StepDone", "run_mission"]


@dataclass(frozen=True)
class StepDone:
    """A mission step is complete.

    Attributes
    ----------
    step : int
        0 after the first photos, then 1 … ``steps``.
    states : tuple of AgentState
        Every UAV after the step, in UAV order.
    """

    step: int
    states: tuple[AgentState, ...]


Sense = Callable[[PhotoRequest], Observation]
OnStep = Callable[[StepDone], None]


def _steps(team: Team, steps: int) -> Generator[PhotoRequest | StepDone, Photo | None, None]:
    states = yield from _photos(team.start_steps())
    yield StepDone(0, tuple(states))
    for step in range(1, steps + 1):
        states = yield from _photos(team.round_steps(step))
        yield StepDone(step, tuple(states))


def _photos(round_: TeamSteps) -> Generator[PhotoRequest, Photo | None, list[AgentState]]:
    """Pass a round's photo requests up and the answers down."""
    request = next(round_)
    while True:
        obs = yield request
        if obs is None:
            raise RuntimeError(f"no observation for {request}: call Mission.answer() first")
        try:
            request = round_.send(obs)
        except StopIteration as done:
            return done.value


class Mission:
    """A mission's decision loop, step 0 and ``steps`` rounds of ``team``.

    Parameters
    ----------
    team : Team
    steps : int
        Decision steps (rounds) after step 0.
    """

    def __init__(self, team: Team, steps: int) -> None:
        if steps < 0:
            raise ValueError(f"steps must be >= 0, got {steps!r}")
        self.team = team
        self.steps = steps
        self._gen = _steps(team, steps)
        self._answer: Photo | None = None
        self._asking: PhotoRequest | None = None

    def __iter__(self) -> Iterator[PhotoRequest | StepDone]:
        return self

    def __next__(self) -> PhotoRequest | StepDone:
        answer, self._answer = self._answer, None
        item = self._gen.send(answer) if answer is not None else next(self._gen)
        self._asking = item if isinstance(item, PhotoRequest) else None
        return item

    def answer(self, observation: Observation, *, reached: Pose | None = None) -> None:
        """The photo the last :class:`~autonomy.team.PhotoRequest` asked for, and the
        lattice pose the UAV is at (default: the one requested; a replay gives the pose
        the logged flight was at).

        Raises
        ------
        RuntimeError
            When the last item was no photo request (or it was answered already).
        """
        asking = self._waiting("answer")
        self._answer = (observation, asking.pose if reached is None else reached)

    def skip(self) -> None:
        """The last :class:`~autonomy.team.PhotoRequest` gets no photo: the UAV misses
        this turn (in flight, its link is lost). It keeps its pose and map and sends no
        news; the planner's choice for the turn is dropped.

        Raises
        ------
        RuntimeError
            When the last item was no photo request (or it was answered already).
        """
        self._answer = (None, self._waiting("skip").pose)

    def _waiting(self, caller: str) -> PhotoRequest:
        """The request waiting for its answer, now answered by ``caller``."""
        if self._asking is None:
            raise RuntimeError(f"Mission.{caller}(): no photo request is waiting for a photo")
        asking, self._asking = self._asking, None
        return asking


def run_mission(team: Team, steps: int, sense: Sense, on_step: OnStep | None = None) -> None:
    """Run a mission synchronously: ``sense(request)`` answers every photo request,
    ``on_step(done)`` (optional) hears every completed step. An exception from either
    ends the mission there."""
    mission = Mission(team, steps)
    for item in mission:
        if isinstance(item, PhotoRequest):
            mission.answer(sense(item))
        elif on_step is not None:
            on_step(item)
