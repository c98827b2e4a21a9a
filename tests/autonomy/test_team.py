import itertools

import numpy as np
import pytest

from autonomy.belief import misalignment
from autonomy.comm import CommGraph
from autonomy.fusion import FusionParams
from autonomy.lattice import Field, Lattice, Pose
from autonomy.loop import run_mission
from autonomy.mapping import MappingConfig, make_mapper
from autonomy.news import build_news
from autonomy.planners import IGdPlanner, IGPlanner
from autonomy.sensor import Observation, SensorModel
from autonomy.team import Agent, Sharing, Team


def make_team(n: int, seed: int = 0):
    field = Field(50.0, 100)
    lat = Lattice(field)
    sensor = SensorModel()
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n + 1)]
    agents = [
        Agent(
            i,
            Pose(2 * i, 3, 1),
            make_mapper(100, sensor, MappingConfig()),
            IGPlanner(lat, sensor),
            rngs[i],
        )
        for i in range(n)
    ]
    return Team(agents, rngs[-1]), lat, sensor


def recording_sense(lat, sensor, log):
    def sense(request):
        uav_id, pose = request.uav, request.pose
        log.append((request.step, uav_id, pose))
        n, e, h = lat.to_metres(pose)
        rows, cols = sensor.footprint(lat.field, n, e, h)
        z = np.ones((rows.stop - rows.start, cols.stop - cols.start), dtype=np.uint8)
        return Observation(rows, cols, z, n, e, h)

    return sense


def test_every_uav_acts_once_per_round_in_a_shuffled_order():
    team, lat, sensor = make_team(4)
    log = []
    run_mission(team, 12, recording_sense(lat, sensor, log))
    assert [u for step, u, _ in log if step == 0] == [0, 1, 2, 3]
    orders = set()
    for k in range(1, 13):
        order = tuple(u for step, u, _ in log if step == k)
        assert sorted(order) == [0, 1, 2, 3]
        orders.add(order)
    assert len(orders) > 3


def test_poses_are_those_sensed_and_states_carry_the_metrics():
    team, lat, sensor = make_team(1)
    log = []
    done = []
    run_mission(team, 1, recording_sense(lat, sensor, log), done.append)
    assert [d.step for d in done] == [0, 1]
    states = done[-1].states
    assert states[0].pose == log[-1][2] == team.agents[0].pose
    assert lat.contains(states[0].pose)
    assert states[0].altitude_m == lat.altitude_m(states[0].pose.level)
    assert 0 < states[0].coverage < 1 and np.isnan(states[0].mse)  # no truth given


def test_same_seed_same_rounds():
    runs = []
    for _ in range(2):
        team, lat, sensor = make_team(3, seed=5)
        log = []
        run_mission(team, 10, recording_sense(lat, sensor, log))
        runs.append(log)
    assert runs[0] == runs[1]


# ---- communication graph ---------------------------------------------------------------


# ---- IGd -------------------------------------------------------------------------------


def test_igd_discounts_by_the_neighbours_footprints_and_equals_ig_alone():
    lat, sensor = Lattice(), SensorModel()
    belief = np.random.default_rng(0).uniform(0.05, 0.95, (400, 400))
    ig, igd = IGPlanner(lat, sensor), IGdPlanner(lat, sensor)
    pose = Pose(8, 8, 2)
    for seed in range(5):
        assert igd.plan(belief, pose, rng=np.random.default_rng(seed)) == ig.plan(
            belief, pose, rng=np.random.default_rng(seed)
        )
    # A neighbour exactly where IG would go removes that option (discount 0).
    best = ig.plan(belief, pose, rng=np.random.default_rng(0))
    blocked = igd.plan(belief, pose, rng=np.random.default_rng(0), neighbours=[pose.moved(best)])
    assert blocked != best
    # A neighbour far away (disjoint footprints) changes nothing.
    far = igd.plan(belief, pose, rng=np.random.default_rng(0), neighbours=[Pose(0, 16, 0)])
    assert far == best


# ---- news exchange ---------------------------------------------------------------------


def sharing_team(mode: str, rule: str = "bayes", masked: bool = False):
    field = Field(50.0, 100)
    lat = Lattice(field)
    sensor = SensorModel()
    rngs = [np.random.default_rng(s) for s in range(4)]
    agents = [
        Agent(
            i,
            Pose(8, 8 + i, 1),
            make_mapper(100, sensor, MappingConfig()),
            IGPlanner(lat, sensor),
            rngs[i],
        )
        for i in range(3)
    ]
    team = Team(
        agents,
        rngs[3],
        comm=CommGraph(lat, "euclidean", 100.0),
        sharing=Sharing(mode, rule, masked, FusionParams()),
    )
    return team, lat, sensor


def photo(lat, sensor, pose, value=1):
    n, e, h = lat.to_metres(pose)
    rows, cols = sensor.footprint(lat.field, n, e, h)
    z = np.full((rows.stop - rows.start, cols.stop - cols.start), value, dtype=np.uint8)
    return Observation(rows, cols, z, n, e, h)


def test_an_observation_reaches_a_receiver_once_however_often_they_meet():
    for mode in ("bs", "bm"):
        team, lat, sensor = sharing_team(mode)
        sender, receiver = team.agents[0], team.agents[1]
        obs = photo(lat, sensor, sender.pose)
        sender.integrate(sender.pose, obs)
        for a in team.agents[1:]:
            a.last_observation = photo(lat, sensor, a.pose, value=0)
        team._share(sender)
        once = receiver.mapper.belief.copy()
        team._share(sender)  # meet again with no new observation
        np.testing.assert_array_equal(receiver.mapper.belief, once)
        news = build_news(
            [obs], sensor=sensor, config=MappingConfig(), sender=0, sender_altitude_m=obs.altitude_m
        )
        expect = make_mapper(100, sensor, MappingConfig())
        expect.fuse(news, "bayes")
        np.testing.assert_allclose(once, expect.belief, atol=1e-15)


def share_with_only_uav1_in_range(mode: str):
    """UAV 0 photographs, then meets UAV 1 (in range) but not UAV 2 (far away)."""
    team, lat, sensor = sharing_team(mode)
    sender = team.agents[0]
    sender.integrate(sender.pose, photo(lat, sensor, sender.pose))
    team.agents[1].last_observation = photo(lat, sensor, team.agents[1].pose, value=0)
    team.agents[2].last_observation = photo(lat, sensor, Pose(0, 0, 0))
    team.comm = CommGraph(lat, "euclidean", 5.0)
    team._share(sender)
    return sender.news


def test_bs_resets_the_senders_news_bm_resets_only_the_pair_exchanged():
    bm = share_with_only_uav1_in_range("bm")
    assert bm.pending(1) == [] and len(bm.pending(2)) == 1
    bs = share_with_only_uav1_in_range("bs")
    assert bs.pending(1) == [] and bs.pending(2) == []


def test_no_sharing_keeps_the_maps_apart_and_sharing_brings_them_together():
    spread = {}
    for mode in ("none", "bm"):
        team, lat, sensor = sharing_team(mode)
        log = []
        run_mission(team, 5, recording_sense(lat, sensor, log))
        spread[mode] = team.misalignment()
    assert spread["bm"] < spread["none"]


def test_misalignment_by_sorting_equals_the_pairwise_mean():
    rng = np.random.default_rng(1)
    for n in (2, 3, 5):
        maps = [rng.random((7, 9)) for _ in range(n)]
        pairs = [np.mean(np.abs(a - b)) for a, b in itertools.combinations(maps, 2)]
        assert misalignment(maps) == pytest.approx(np.mean(pairs), rel=1e-12)
    assert misalignment([maps[0]]) == 0.0
