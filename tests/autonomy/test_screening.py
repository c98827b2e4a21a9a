import numpy as np
import pytest

from autonomy.boxes import iou
from autonomy.lattice import Action, Lattice, Pose
from autonomy.planners import IGdPlanner, IGPlanner, choose_best, information_gain
from autonomy.scratch import Scratch
from autonomy.screening import (
    CELL_ERROR_NATS,
    candidate_gain,
    clear_winner,
    contenders,
    negative_gain,
)
from autonomy.sensor import SensorModel

RATES = [1e-6, 1e-3, 0.05, 0.2, 0.35, 0.49, 0.4999]


def _beliefs(rng: np.random.Generator) -> np.ndarray:
    """Beliefs over [0, 1], dense near both ends (where float32 loses p or 1 − p)."""
    tiny = 10.0 ** rng.uniform(-12, 0, 40_000)
    return np.concatenate(
        [rng.random(40_000), tiny, 1.0 - tiny, [0.0, 1.0, 0.5, 1e-12, 1.0 - 1e-12]]
    )


def _in_a_map(p: np.ndarray) -> np.ndarray:
    """``p`` (5 n cells) as a box of a larger map, the planner's case: the compiled
    screen takes it where the kernels are built."""
    cols = p.size // 5
    field = np.full((7, cols + 9), 0.5)
    field[1:6, 2 : cols + 2] = p.reshape(5, cols)
    return field[1:6, 2 : cols + 2]


@pytest.mark.parametrize("as_box", [False, True], ids=["numpy", "box of a map"])
@pytest.mark.parametrize("fp", RATES)
def test_float32_gain_is_within_a_quarter_of_its_bound_of_float64(fp, as_box):
    p = _beliefs(np.random.default_rng(0))
    if as_box:
        p = _in_a_map(p)
    for fn in (fp, min(1.6 * fp, 0.4999), 0.3 * fp):
        approx = -negative_gain(p, fp, fn, Scratch()).astype(np.float64)
        exact = information_gain(p, false_positive=fp, false_negative=fn)
        assert np.all(approx >= 0.0)
        assert np.max(np.abs(approx - exact)) < CELL_ERROR_NATS / 4


def test_candidate_total_bounds_the_float64_sum():
    rng = np.random.default_rng(1)
    for _ in range(20):
        p = rng.uniform(0.0, 1.0, (100, 100))
        fp = float(rng.uniform(0.01, 0.45))
        gain, bound = candidate_gain(negative_gain(p, fp, fp, Scratch()))
        exact = float(information_gain(p, fp).sum())
        assert abs(gain - exact) <= bound
        assert bound == pytest.approx(p.size * CELL_ERROR_NATS, rel=1e-6)


def test_clear_winner_only_when_the_bounds_separate_the_best():
    a, b, c = Action.LEFT, Action.RIGHT, Action.UP
    assert clear_winner({a: 10.0, b: 9.0, c: 1.0}, {a: 0.4, b: 0.4, c: 0.4}) is a
    assert clear_winner({a: 10.0, b: 9.5, c: 1.0}, {a: 0.3, b: 0.3, c: 0.3}) is None
    assert clear_winner({a: 5.0, b: 5.0}, {a: 0.0, b: 0.0}) is None  # a tie: rng decides
    # Within choose_best's 1e-12 relative tie tolerance of the best: undecided.
    assert clear_winner({a: 1.0, b: 1.0 - 5e-13}, {a: 0.0, b: 0.0}) is None
    assert clear_winner({a: 1.0, b: 1.0 - 1.5e-12}, {a: 0.0, b: 0.0}) is None  # margin 2e-12
    assert clear_winner({a: 1.0, b: 1.0 - 5e-12}, {a: 0.0, b: 0.0}) is a
    assert clear_winner({c: 0.0}, {c: 1.0}) is c  # one candidate needs no gains
    assert clear_winner({a: float("nan"), b: 1.0}, {a: 0.1, b: 0.1}) is None


def _exact_plan(gains_of, planner, belief, pose, rng, neighbours=()):
    """What the planner chose before the screen: choose_best on the float64 gains."""
    gains = gains_of(belief, pose)
    others = [planner.footprint(n) for n in neighbours]
    for act in gains:
        mine = planner.footprint(pose.moved(act))
        for fp in others:
            gains[act] *= 1.0 - iou(mine, fp)
    return choose_best(gains, rng)


@pytest.mark.parametrize("kind", [IGPlanner, IGdPlanner])
@pytest.mark.parametrize("fov_deg", [30.0, 60.0])
def test_screened_plans_equal_the_float64_plans_and_draw_the_same_randoms(kind, fov_deg):
    lat, sensor = Lattice(), SensorModel(fov_deg=fov_deg)
    planner = kind(lat, sensor)
    rng = np.random.default_rng(2)
    screened_rng, exact_rng = np.random.default_rng(9), np.random.default_rng(9)
    base = rng.uniform(0.02, 0.98, (400, 400))
    undecided = decided = 0
    fallbacks = [0]
    float64_gains = planner.gains

    def counted_gains(belief, pose, **kwargs):
        fallbacks[0] += 1
        return float64_gains(belief, pose, **kwargs)

    planner.gains = counted_gains
    for k in range(120):
        # Uniform maps (exact ties), maps nearly known everywhere (near-ties within
        # float32's reach) and ordinary ones, in one planner so that its screen
        # backoff is exercised too.
        style = k % 4
        if style == 0:
            belief = np.full((400, 400), 0.5)
        elif style == 1:
            belief = np.where(base > 0.5, 1.0 - 1e-9, 1e-9) + rng.uniform(0, 1e-10, base.shape)
        else:
            belief = np.clip(base + rng.normal(0.0, 0.05, base.shape), 1e-12, 1 - 1e-12)
        pose = Pose(int(rng.integers(0, 17)), int(rng.integers(0, 17)), int(rng.integers(0, 6)))
        neighbours = [Pose(int(rng.integers(0, 17)), int(rng.integers(0, 17)), 2)]
        before = fallbacks[0]
        screened = planner.plan(belief, pose, rng=screened_rng, neighbours=neighbours)
        decided += fallbacks[0] == before
        exact = _exact_plan(
            float64_gains,
            planner,
            belief,
            pose,
            exact_rng,
            neighbours if kind is IGdPlanner else (),
        )
        assert screened == exact, f"step {k}, style {style}"
        undecided += planner._skip_screen > 0
        # Same draws: the streams are still in step.
        assert screened_rng.bit_generator.state == exact_rng.bit_generator.state
    assert undecided > 0  # the near-ties did reach the float64 fallback
    assert decided > 30  # and the screen alone decided many plans


class _PerfectLowSensor(SensorModel):
    """A sensor that never errs at the lowest level (SensorModel itself forbids it)."""

    def rates(self, altitude_m: float) -> tuple[float, float]:
        fp, fn = super().rates(altitude_m)
        return (0.0, 0.0) if altitude_m < 6.0 else (fp, fn)


def test_contenders_keep_every_action_that_can_win_or_tie():
    a, b, c, d = Action.LEFT, Action.RIGHT, Action.UP, Action.DOWN
    approx = {a: 10.0, b: 9.5, c: 1.0, d: 9.0}
    bound = {a: 0.3, b: 0.3, c: 0.3, d: 0.3}
    assert contenders(approx, bound) == {a, b}  # d: 9.3 < 9.7, c far below
    assert contenders({a: 1.0, b: 1.0}, {a: 0.0, b: 0.0}) == {a, b}
    # Within the tie tolerance below the best's lower bound: kept (it may tie).
    assert contenders({a: 1.0, b: 1.0 - 1.5e-12}, {a: 0.0, b: 0.0}) == {a, b}
    assert contenders({a: 1.0, b: 1.0 - 5e-12}, {a: 0.0, b: 0.0}) == {a}
    assert contenders({a: float("nan"), b: 1.0}, {a: 0.0, b: 0.0}) == {a, b}


def test_gains_of_the_needed_levels_are_the_full_gains_to_the_bit():
    lat, sensor = Lattice(), SensorModel()
    planner = IGPlanner(lat, sensor)
    belief = np.random.default_rng(5).uniform(1e-12, 1.0, (400, 400))
    pose = Pose(8, 8, 2)
    full = planner.gains(belief, pose)
    some = planner.gains(belief, pose, needed=frozenset({Action.UP}))
    assert list(some) == [Action.UP]  # UP is alone on its level
    same_level = planner.gains(belief, pose, needed=frozenset({Action.LEFT}))
    assert set(same_level) == {Action.LEFT, Action.RIGHT, Action.FRONT, Action.BACK, Action.HOVER}
    for part in (some, same_level):
        assert all(part[k] == full[k] for k in part)
        assert list(part) == [k for k in full if k in part]  # choose_best's order


def test_a_sensor_with_a_perfect_level_is_not_screened():
    lat = Lattice()
    planner = IGPlanner(lat, _PerfectLowSensor())
    assert planner.screened_gains(np.full((400, 400), 0.5), Pose(8, 8, 2)) is None
    belief = np.random.default_rng(3).uniform(0.01, 0.99, (400, 400))
    rng_a, rng_b = np.random.default_rng(4), np.random.default_rng(4)
    assert planner.plan(belief, Pose(8, 8, 0), rng=rng_a) == choose_best(
        planner.gains(belief, Pose(8, 8, 0)), rng_b
    )
