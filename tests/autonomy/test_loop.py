"""The one decision loop: photo requests in order, answered, and a StepDone per step."""

import numpy as np
import pytest

from autonomy.lattice import Field, Lattice, Pose
from autonomy.loop import Mission, StepDone, run_mission
from autonomy.mapping import MappingConfig, make_mapper
from autonomy.planners import IGPlanner
from autonomy.sensor import Observation, SensorModel
from autonomy.team import Agent, PhotoRequest, Team


def team_of(n: int, seed: int = 0) -> tuple[Team, Lattice, SensorModel]:
    lat = Lattice(Field(50.0, 60))
    sensor = SensorModel()
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n + 1)]
    agents = [
        Agent(
            i,
            Pose(3 * i, 2, 1),
            make_mapper(60, sensor, MappingConfig()),
            IGPlanner(lat, sensor),
            rngs[i],
            truth=np.zeros((60, 60), np.uint8),
        )
        for i in range(n)
    ]
    return Team(agents, rngs[-1]), lat, sensor


def photograph(lat: Lattice, sensor: SensorModel, request: PhotoRequest) -> Observation:
    n, e, h = lat.to_metres(request.pose)
    rows, cols = sensor.footprint(lat.field, n, e, h)
    z = np.ones((rows.stop - rows.start, cols.stop - cols.start), np.uint8)
    return Observation(rows, cols, z, n, e, h)


def test_mission_yields_every_uavs_photo_then_a_step_done_for_each_step():
    team, lat, sensor = team_of(3)
    mission = Mission(team, 4)
    items = []
    for item in mission:
        items.append(item)
        if isinstance(item, PhotoRequest):
            mission.answer(photograph(lat, sensor, item))
    done = [i for i in items if isinstance(i, StepDone)]
    assert [d.step for d in done] == [0, 1, 2, 3, 4]
    # Each step: three photo requests of that step, then its StepDone.
    for k, d in enumerate(done):
        start = items.index(d) - 3
        requests = items[start : items.index(d)]
        assert all(isinstance(r, PhotoRequest) and r.step == k for r in requests)
        assert sorted(r.uav for r in requests) == [0, 1, 2]
        assert [s.uav for s in d.states] == [0, 1, 2]
    assert len(items) == 5 * 4
    # Step 0 photographs the start poses, in UAV order.
    assert [(r.uav, r.pose) for r in items[:3]] == [
        (a.uav_id, Pose(3 * a.uav_id, 2, 1)) for a in team.agents
    ]


def _drive(by_hand: bool) -> tuple[list[tuple[int, int, Pose]], list[StepDone]]:
    team, lat, sensor = team_of(2, seed=4)
    log: list[tuple[int, int, Pose]] = []
    done: list[StepDone] = []

    def sense(request: PhotoRequest) -> Observation:
        log.append((request.step, request.uav, request.pose))
        return photograph(lat, sensor, request)

    if not by_hand:
        run_mission(team, 6, sense, done.append)
        return log, done
    mission = Mission(team, 6)
    for item in mission:
        if isinstance(item, PhotoRequest):
            mission.answer(sense(item))
        else:
            done.append(item)
    return log, done


def test_run_mission_is_the_same_loop_as_driving_it_by_hand():
    assert _drive(by_hand=False) == _drive(by_hand=True)


def test_an_unanswered_request_is_an_error_and_zero_steps_is_just_the_first_photo():
    team, lat, sensor = team_of(1)
    mission = Mission(team, 2)
    assert isinstance(next(mission), PhotoRequest)
    with pytest.raises(RuntimeError, match="answer"):
        next(mission)
    team, lat, sensor = team_of(1)
    done: list[StepDone] = []
    run_mission(team, 0, lambda r: photograph(lat, sensor, r), done.append)
    assert [d.step for d in done] == [0]
    with pytest.raises(ValueError, match="steps"):
        Mission(team, -1)


def test_an_error_in_on_step_ends_the_mission_after_that_step():
    team, lat, sensor = team_of(1)
    seen: list[int] = []

    def on_step(done: StepDone) -> None:
        seen.append(done.step)
        if done.step == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_mission(team, 10, lambda r: photograph(lat, sensor, r), on_step)
    assert seen == [0, 1, 2]


def test_an_answer_without_a_waiting_request_is_an_error():
    team, lat, sensor = team_of(1)
    mission = Mission(team, 1)
    request = next(mission)
    assert isinstance(request, PhotoRequest)
    photo = photograph(lat, sensor, request)
    mission.answer(photo)
    with pytest.raises(RuntimeError, match="no photo request"):
        mission.answer(photo)  # twice
    done = next(mission)
    assert isinstance(done, StepDone)
    with pytest.raises(RuntimeError, match="no photo request"):
        mission.answer(photo)  # after a StepDone


def test_a_skipped_turn_leaves_that_uav_as_it_was_and_the_others_go_on():
    team, lat, sensor = team_of(3)
    mission = Mission(team, 3)
    before = None
    for item in mission:
        if isinstance(item, StepDone):
            if item.step == 0:
                before = (team.agents[1].pose, team.agents[1].mapper.belief.copy())
            continue
        if item.uav == 1 and item.step >= 1:
            mission.skip()
        else:
            mission.answer(photograph(lat, sensor, item))
    assert before is not None
    pose, belief = before
    assert team.agents[1].pose == pose  # never moved
    assert np.array_equal(team.agents[1].mapper.belief, belief)  # no photo, no news
    assert all(a.pose != Pose(3 * a.uav_id, 2, 1) for a in (team.agents[0], team.agents[2]))
    with pytest.raises(RuntimeError, match="no photo request"):
        mission.skip()  # nothing waiting


def test_a_relocated_uav_plans_its_next_move_from_there():
    team, lat, sensor = team_of(1)
    mission = Mission(team, 1)
    mission.answer(photograph(lat, sensor, next(mission)))
    assert isinstance(next(mission), StepDone)
    team.relocate(0, Pose(5, 6, 2))
    request = next(mission)
    assert isinstance(request, PhotoRequest)
    d = (request.pose.north - 5, request.pose.east - 6, request.pose.level - 2)
    assert max(abs(x) for x in d) <= 1  # one lattice move from the new pose
    with pytest.raises(ValueError, match="no UAV 5"):
        team.relocate(5, Pose(0, 0, 0))
