import numpy as np

from autonomy.lattice import Field, Lattice, Pose
from autonomy.mapping import BeliefMapper, MappingConfig
from autonomy.planners import IGPlanner
from autonomy.sensor import Observation, SensorModel
from autonomy.team import Agent, Team


def make_team(n: int, seed: int = 0):
    field = Field(50.0, 100)
    lat = Lattice(field)
    sensor = SensorModel()
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n + 1)]
    agents = [
        Agent(
            i,
            Pose(2 * i, 3, 1),
            BeliefMapper(100, sensor, MappingConfig()),
            IGPlanner(lat, sensor),
            rngs[i],
        )
        for i in range(n)
    ]
    return Team(agents, rngs[-1]), lat, sensor


def recording_sense(lat, sensor, log):
    def sense(uav_id, pose):
        log.append((uav_id, pose))
        n, e, h = lat.to_metres(pose)
        rows, cols = sensor.footprint(lat.field, n, e, h)
        z = np.ones((rows.stop - rows.start, cols.stop - cols.start), dtype=np.uint8)
        return Observation(rows, cols, z, n, e, h)

    return sense


def test_every_uav_acts_once_per_round_in_a_shuffled_order():
    team, lat, sensor = make_team(4)
    log = []
    sense = recording_sense(lat, sensor, log)
    team.start(sense)
    assert [u for u, _ in log] == [0, 1, 2, 3]
    orders = set()
    for _ in range(12):
        log.clear()
        team.round(sense)
        order = tuple(u for u, _ in log)
        assert sorted(order) == [0, 1, 2, 3]
        orders.add(order)
    assert len(orders) > 3


def test_poses_are_those_sensed_and_states_carry_the_metrics():
    team, lat, sensor = make_team(1)
    log = []
    sense = recording_sense(lat, sensor, log)
    team.start(sense)
    states = team.round(sense)
    assert states[0].pose == log[-1][1] == team.agents[0].pose
    assert lat.contains(states[0].pose)
    assert states[0].altitude_m == lat.altitude_m(states[0].pose.level)
    assert 0 < states[0].coverage < 1 and np.isnan(states[0].mse)  # no truth given


def test_same_seed_same_rounds():
    runs = []
    for _ in range(2):
        team, lat, sensor = make_team(3, seed=5)
        log = []
        sense = recording_sense(lat, sensor, log)
        team.start(sense)
        for _ in range(10):
            team.round(sense)
        runs.append(log)
    assert runs[0] == runs[1]
