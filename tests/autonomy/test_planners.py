import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from autonomy.belief import bayes_update, cell_entropy
from autonomy.lattice import Action, Lattice, Pose
from autonomy.planners import (
    IGPlanner,
    RandomPlanner,
    SweepPlanner,
    best_sweep_level,
    choose_best,
    information_gain,
)
from autonomy.sensor import SensorModel


def brute_force_ig(p: float, fp: float, fn: float) -> float:
    """H(p) − Σ_z P(z) H(p⁺(z)), written out over z ∈ {0, 1}."""
    h_prior = cell_entropy(p)
    expected = 0.0
    for z in (0, 1):
        like1 = (1 - fn) if z == 1 else fn
        like0 = fp if z == 1 else (1 - fp)
        pz = p * like1 + (1 - p) * like0
        post = p * like1 / pz
        expected += pz * cell_entropy(post)
    return float(h_prior - expected)


@given(
    st.floats(1e-9, 1 - 1e-9),
    st.floats(1e-6, 0.5),
)
def test_ig_equals_brute_force_expectation_symmetric(p, sigma):
    got = float(information_gain(np.array([p]), sigma)[0])
    assert got == pytest.approx(brute_force_ig(p, sigma, sigma), abs=1e-12)
    assert got >= 0.0


@given(st.floats(1e-9, 1 - 1e-9), st.floats(1e-6, 0.5), st.floats(1e-6, 0.5))
def test_ig_equals_brute_force_expectation_asymmetric(p, fp, fn):
    got = float(information_gain(p, false_positive=fp, false_negative=fn))
    assert got == pytest.approx(brute_force_ig(p, fp, fn), abs=1e-12)


@pytest.mark.parametrize("sigma", [0.078, 0.15, 0.277, 0.386])
def test_ig_is_maximal_at_one_half(sigma):
    p = np.linspace(0.001, 0.999, 999)
    ig = information_gain(p, sigma)
    assert p[np.argmax(ig)] == pytest.approx(0.5)
    assert np.all(ig >= 0)
    assert float(information_gain(0.5, 0.5)) == 0.0


def test_ig_elementwise_over_any_shape_and_validates():
    b = np.random.default_rng(0).random((3, 4, 5))
    assert information_gain(b, 0.2).shape == (3, 4, 5)
    with pytest.raises(ValueError, match="false_positive"):
        information_gain(b, false_positive=0.1)
    with pytest.raises(ValueError):
        information_gain(b)


def test_footprint_gain_is_the_sum_over_its_cells():
    lat, sensor = Lattice(), SensorModel()
    rng = np.random.default_rng(1)
    belief = rng.uniform(0.01, 0.99, (400, 400))
    planner = IGPlanner(lat, sensor)
    pose = Pose(8, 8, 2)
    gains = planner.gains(belief, pose)
    assert set(gains) == set(lat.admissible(pose))
    for action, gain in gains.items():
        target = pose.moved(action)
        rows, cols = sensor.footprint(lat.field, *lat.to_metres(target))
        sigma = sensor.error_rate(lat.altitude_m(target.level))
        assert gain == pytest.approx(information_gain(belief[rows, cols], sigma).sum(), rel=1e-12)
    assert planner.plan(belief, pose, rng=rng) == max(gains, key=gains.get)


def test_ig_prefers_the_uncertain_region():
    lat, sensor = Lattice(), SensorModel()
    belief = np.full((400, 400), 1e-6)
    belief[:, 240:] = 0.5  # the east is unknown
    assert (
        IGPlanner(lat, sensor).plan(belief, Pose(8, 8, 2), rng=np.random.default_rng(0))
        == Action.RIGHT
    )


def test_ties_are_broken_at_random_with_the_seed():
    gains = {Action.LEFT: 1.0, Action.RIGHT: 1.0, Action.UP: 0.5}
    picks = {choose_best(gains, np.random.default_rng(s)) for s in range(40)}
    assert picks == {Action.LEFT, Action.RIGHT}
    a = [choose_best(gains, np.random.default_rng(7)) for _ in range(3)]
    b = [choose_best(gains, np.random.default_rng(7)) for _ in range(3)]
    assert a == b


def test_random_planner_offers_only_admissible_actions_and_all_of_them():
    lat = Lattice()
    rng = np.random.default_rng(3)
    pose = Pose(0, 0, 0)
    seen = {RandomPlanner(lat).plan(None, pose, rng=rng) for _ in range(200)}
    assert seen == set(lat.admissible(pose))


def test_sweep_level_default_is_21_65_m():
    lat = Lattice()
    level = best_sweep_level(lat, SensorModel())
    assert lat.altitude_m(level) == pytest.approx(21.65, abs=0.01)


def test_sweep_climbs_then_covers_every_waypoint_one_step_at_a_time():
    lat = Lattice()
    planner = SweepPlanner(lat, 3)
    pose = Pose(0, 0, 0)
    rng = np.random.default_rng(0)
    visited = set()
    for _ in range(3 + 17 * 17 - 1):
        action = planner.plan(None, pose, rng=rng)
        assert action in lat.admissible(pose)
        assert action != Action.HOVER
        pose = pose.moved(action)
        if pose.level == 3:
            visited.add((pose.north, pose.east))
    assert pose.level == 3
    assert len(visited) == 17 * 17
    # At the end of the pattern it turns round instead of stopping.
    nxt = pose.moved(planner.plan(None, pose, rng=rng))
    assert nxt != pose and lat.contains(nxt)


def test_planner_chooses_by_gain_not_by_order_after_an_update():
    lat, sensor = Lattice(), SensorModel()
    belief = np.full((400, 400), 0.5)
    rows, cols = sensor.footprint(lat.field, *lat.to_metres(Pose(8, 8, 2)))
    z = np.ones((rows.stop - rows.start, cols.stop - cols.start), dtype=np.uint8)
    belief[rows, cols] = bayes_update(
        belief[rows, cols], z, false_positive=0.01, false_negative=0.01
    )
    gains = IGPlanner(lat, sensor).gains(belief, Pose(8, 8, 2))
    assert gains[Action.HOVER] < min(
        gains[a] for a in (Action.LEFT, Action.RIGHT, Action.FRONT, Action.BACK)
    )
