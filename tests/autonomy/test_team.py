import numpy as np
import pytest

from autonomy.alignment import misalignment
from autonomy.comm import CommGraph
from autonomy.fusion import FusionParams
from autonomy.lattice import Action, Field, Lattice, Pose
from autonomy.loop import Mission, run_mission
from autonomy.mapping import MappingConfig, make_mapper
from autonomy.news import build_news
from autonomy.params import InvalidSetting
from autonomy.planners import IGdPlanner, IGPlanner
from autonomy.sensor import Observation, SensorModel
from autonomy.team import SCHEDULES, Agent, PhotoRequest, Rounds, Sharing, Team


def make_team(n: int, seed: int = 0, **team_options):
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
    return Team(agents, rngs[-1], **team_options), lat, sensor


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
        # Kept up to date from the regions the photos, the LBP and the fusions changed:
        # the same number, bit for bit, as summed afresh over the whole maps.
        assert spread[mode] == misalignment([a.mapper.belief for a in team.agents])
    assert spread["bm"] < spread["none"]


# ---- round schedules -------------------------------------------------------------------

# The team stream of seed 10 orders the three rounds of two UAVs (1, 0), (0, 1), (1, 0)
# (test_the_order_seed_gives_the_orders_the_cases_were_checked_with).
ORDER_SEED = 10
R, L, F, H = Action.RIGHT, Action.LEFT, Action.FRONT, Action.HOVER


class Scripted:
    """A planner that flies a fixed list of actions and logs what it was told."""

    def __init__(self, uav: int, moves: list[Action], log: list) -> None:
        self.uav, self.moves, self.log = uav, list(moves), log

    def plan(self, belief, pose, *, rng, neighbours=()):
        self.log.append(("plan", self.uav, tuple(neighbours)))
        return self.moves.pop(0)

    def reset(self) -> None:
        pass


def scripted_team(schedule: str, starts: list[Pose], moves: list[list[Action]]):
    """Two UAVs on a 100-cell field, BM + Bayes, neighbours within one lattice step;
    every plan, photo, map update and share goes to the returned log."""
    lat, sensor = Lattice(Field(50.0, 100)), SensorModel()
    log: list = []
    agents = [
        Agent(
            i,
            starts[i],
            make_mapper(100, sensor, MappingConfig()),
            Scripted(i, moves[i], log),
            np.random.default_rng(i),
        )
        for i in range(2)
    ]
    team = Team(
        agents,
        np.random.default_rng(ORDER_SEED),
        comm=CommGraph(lat, metric="lattice-box", range_steps=1.0),
        sharing=Sharing("bm"),
        rounds=Rounds(schedule),
    )
    for a in agents:
        integrate = a.integrate

        def logged(pose, obs, a=a, integrate=integrate):
            log.append(("update", a.uav_id))
            integrate(pose, obs)

        a.integrate = logged
    share = team._share

    def logged_share(sender):
        log.append(("share", sender.uav_id, tuple(b.uav_id for b in team.neighbours(sender))))
        share(sender)

    team._share = logged_share

    def sense(request):
        log.append(("sense", request.uav, request.pose))
        return photo(lat, sensor, request.pose)

    return team, log, sense


def run_scripted(schedule, starts, moves):
    team, log, sense = scripted_team(schedule, starts, moves)
    run_mission(team, 3, sense)
    return log, team


def step0(in_range: bool, starts: list[Pose]):
    """Step 0 is the same under both schedules: each UAV's photo and update in UAV
    order, then the shares in UAV order."""
    return [
        ("sense", 0, starts[0]),
        ("update", 0),
        ("sense", 1, starts[1]),
        ("update", 1),
        ("share", 0, (1,) if in_range else ()),
        ("share", 1, (0,) if in_range else ()),
    ]


def test_sequential_rounds_plan_sense_update_share_one_uav_at_a_time():
    # Side by side, one step apart east, flying north: in range whoever has moved.
    starts = [Pose(0, 0, 1), Pose(0, 1, 1)]
    log, team = run_scripted("sequential", starts, [[F, F, F], [F, F, F]])
    p = Pose
    assert log == [
        *step0(True, starts),
        # round 1, order (1, 0): UAV 0 plans after UAV 1 moved, and sees it there
        ("plan", 1, (p(0, 0, 1),)), ("sense", 1, p(1, 1, 1)), ("update", 1), ("share", 1, (0,)),
        ("plan", 0, (p(1, 1, 1),)), ("sense", 0, p(1, 0, 1)), ("update", 0), ("share", 0, (1,)),
        # round 2, order (0, 1)
        ("plan", 0, (p(1, 1, 1),)), ("sense", 0, p(2, 0, 1)), ("update", 0), ("share", 0, (1,)),
        ("plan", 1, (p(2, 0, 1),)), ("sense", 1, p(2, 1, 1)), ("update", 1), ("share", 1, (0,)),
        # round 3, order (1, 0)
        ("plan", 1, (p(2, 0, 1),)), ("sense", 1, p(3, 1, 1)), ("update", 1), ("share", 1, (0,)),
        ("plan", 0, (p(3, 1, 1),)), ("sense", 0, p(3, 0, 1)), ("update", 0), ("share", 0, (1,)),
    ]  # fmt: skip
    assert team.exchanges == 8  # 2 at step 0 and 2 a round


def test_synchronous_rounds_plan_all_then_sense_all_then_share_all():
    starts = [Pose(0, 0, 1), Pose(0, 1, 1)]
    log, team = run_scripted("synchronous", starts, [[F, F, F], [F, F, F]])
    p = Pose
    assert log == [
        *step0(True, starts),
        # round 1: plans in the shuffled order (1, 0), from the maps of the round's start;
        # UAV 0 is told UAV 1's target (the reference's predicted states)
        ("plan", 1, (p(0, 0, 1),)), ("plan", 0, (p(1, 1, 1),)),
        # then photos in UAV order, then every update, then every share at the new poses
        ("sense", 0, p(1, 0, 1)), ("sense", 1, p(1, 1, 1)), ("update", 0), ("update", 1),
        ("share", 0, (1,)), ("share", 1, (0,)),
        # round 2, plan order (0, 1)
        ("plan", 0, (p(1, 1, 1),)), ("plan", 1, (p(2, 0, 1),)),
        ("sense", 0, p(2, 0, 1)), ("sense", 1, p(2, 1, 1)), ("update", 0), ("update", 1),
        ("share", 0, (1,)), ("share", 1, (0,)),
        # round 3, plan order (1, 0)
        ("plan", 1, (p(2, 0, 1),)), ("plan", 0, (p(3, 1, 1),)),
        ("sense", 0, p(3, 0, 1)), ("sense", 1, p(3, 1, 1)), ("update", 0), ("update", 1),
        ("share", 0, (1,)), ("share", 1, (0,)),
    ]  # fmt: skip
    assert team.exchanges == 8


def test_out_of_range_nobody_is_told_anything_under_either_schedule():
    starts = [Pose(0, 0, 1), Pose(0, 8, 1)]  # 8 steps apart, range 1
    for schedule in SCHEDULES:
        log, team = run_scripted(schedule, starts, [[F, F, F], [F, F, F]])
        assert log[:6] == step0(False, starts)
        assert [e for e in log if e[0] == "plan"] == [
            ("plan", u, ()) for u in (1, 0, 0, 1, 1, 0)
        ], schedule
        assert [e for e in log if e[0] == "share"][2:] == [
            ("share", u, ())
            for u in ((1, 0, 0, 1, 1, 0) if schedule == "sequential" else (0, 1) * 3)
        ], schedule
        assert team.exchanges == 0
        for a in team.agents:
            assert a.news is not None and len(a.news) == 4  # everything still to tell


def test_meeting_and_parting_counts_exchanges_at_each_schedules_poses():
    # Two steps apart (out of range). Round 1 (1, 0): UAV 1 comes one step closer,
    # UAV 0 hovers. Round 2 (0, 1): both step east. Round 3 (1, 0): UAV 1 hovers, then
    # UAV 0 steps back west, out of range again.
    starts = [Pose(0, 0, 1), Pose(0, 2, 1)]
    moves = [[H, R, L], [L, R, H]]
    seq, seq_team = run_scripted("sequential", starts, moves)
    syn, syn_team = run_scripted("synchronous", starts, moves)
    shares = {
        "sequential": [e for e in seq if e[0] == "share"],
        "synchronous": [e for e in syn if e[0] == "share"],
    }
    assert shares["sequential"] == [
        ("share", 0, ()), ("share", 1, ()),       # step 0: two steps apart
        ("share", 1, (0,)), ("share", 0, (1,)),   # round 1: (0,1) and (0,0)
        ("share", 0, (1,)), ("share", 1, (0,)),   # round 2: (0,1) meets (0,1), then (0,2)
        ("share", 1, (0,)), ("share", 0, ()),     # round 3: (0,2) tells (0,1) before it leaves
    ]  # fmt: skip
    assert shares["synchronous"] == [
        ("share", 0, ()), ("share", 1, ()),
        ("share", 0, (1,)), ("share", 1, (0,)),
        ("share", 0, (1,)), ("share", 1, (0,)),
        ("share", 0, ()), ("share", 1, ()),       # round 3: only the final poses count
    ]  # fmt: skip
    assert (seq_team.exchanges, syn_team.exchanges) == (5, 4)
    # The same poses in the end, and the same photos.
    assert [a.pose for a in seq_team.agents] == [a.pose for a in syn_team.agents]
    assert sorted(e for e in seq if e[0] == "sense") == sorted(e for e in syn if e[0] == "sense")


def test_a_skipped_turn_in_a_synchronous_round_takes_no_photo_moves_nowhere_sends_nothing():
    starts = [Pose(0, 0, 1), Pose(0, 1, 1)]
    team, log, sense = scripted_team("synchronous", starts, [[F, F, F], [F, F, F]])
    mission = Mission(team, 3)
    for item in mission:
        if isinstance(item, PhotoRequest):
            if (item.step, item.uav) == (2, 1):
                log.append(("skipped", 1))
                mission.skip()
            else:
                mission.answer(sense(item))
    p = Pose
    assert log[6 + 8 :] == [
        # round 2, plan order (0, 1); UAV 1 misses its turn
        ("plan", 0, (p(1, 1, 1),)), ("plan", 1, (p(2, 0, 1),)),
        ("sense", 0, p(2, 0, 1)), ("skipped", 1),
        ("update", 0),  # UAV 1's map is not updated,
        ("share", 0, (1,)),  # it sends nothing (it still hears UAV 0, in range)
        # round 3, plan order (1, 0): UAV 1 plans from where it stayed, (1, 1)
        ("plan", 1, (p(2, 0, 1),)), ("plan", 0, (p(2, 1, 1),)),
        ("sense", 0, p(3, 0, 1)), ("sense", 1, p(2, 1, 1)), ("update", 0), ("update", 1),
        ("share", 0, (1,)), ("share", 1, (0,)),
    ]  # fmt: skip
    assert [a.pose for a in team.agents] == [p(3, 0, 1), p(2, 1, 1)]
    assert team.exchanges == 2 + 2 + 1 + 2
    assert (log.count(("update", 0)), log.count(("update", 1))) == (4, 3)


def test_one_uav_or_no_interaction_makes_the_schedules_the_same():
    comm = CommGraph(Lattice(Field(50.0, 100)))
    for n, sharing in ((1, "bm"), (3, "none")):
        runs = {}
        for schedule in SCHEDULES:
            team, lat, sensor = make_team(
                n, seed=3, comm=comm, sharing=Sharing(sharing), rounds=Rounds(schedule)
            )
            log = []
            run_mission(team, 6, recording_sense(lat, sensor, log))
            photos = sorted(log, key=lambda r: (r[0], r[1]))  # (step, uav): order aside
            runs[schedule] = photos, [a.mapper.belief for a in team.agents]
        assert runs["sequential"][0] == runs["synchronous"][0]
        for a, b in zip(runs["sequential"][1], runs["synchronous"][1], strict=True):
            np.testing.assert_array_equal(a, b)


def test_the_order_seed_gives_the_orders_the_cases_were_checked_with():
    rng = np.random.default_rng(ORDER_SEED)
    assert [tuple(int(i) for i in rng.permutation(2)) for _ in range(3)] == [(1, 0), (0, 1), (1, 0)]


def test_the_schedule_is_a_checked_setting():
    assert Rounds().schedule == "sequential"
    with pytest.raises(InvalidSetting, match="schedule"):
        Rounds("parallel")
