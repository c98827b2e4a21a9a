import math
import pickle

import numpy as np
import pytest

from autonomy.lattice import ACTIONS, Action, Field, Lattice, Pose
from autonomy.sensor import SensorModel


def test_default_lattice_spacings_match_spec():
    lat = Lattice()
    assert lat.spacing_m == pytest.approx(3.125)
    assert lat.level_spacing_m == pytest.approx(5.4127, abs=1e-4)
    np.testing.assert_allclose(
        lat.altitudes_m(), [5.41, 10.83, 16.24, 21.65, 27.06, 32.48], atol=0.006
    )


def test_seven_actions_and_admissibility_at_a_corner_and_inside():
    lat = Lattice()
    assert len(ACTIONS) == 7
    corner = lat.admissible(Pose(0, 0, 0))
    assert set(corner) == {Action.UP, Action.FRONT, Action.RIGHT, Action.HOVER}
    top = lat.admissible(Pose(16, 16, 5))
    assert set(top) == {Action.DOWN, Action.BACK, Action.LEFT, Action.HOVER}
    assert set(lat.admissible(Pose(8, 8, 2))) == set(ACTIONS)
    for pose in (Pose(0, 0, 0), Pose(16, 3, 5), Pose(4, 16, 0)):
        for a in lat.admissible(pose):
            assert lat.contains(pose.moved(a))
        for a in set(ACTIONS) - set(lat.admissible(pose)):
            assert not lat.contains(pose.moved(a))


def test_an_action_is_its_step_and_a_stable_key():
    # Actions hash by identity (fast): still one key each, the same after a round
    # trip through pickle (experiments send configs and results between processes).
    assert [a.delta for a in ACTIONS] == [a.value for a in ACTIONS]
    assert Pose(3, 4, 2).moved(Action.LEFT) == Pose(3, 3, 2)
    keys = {a: i for i, a in enumerate(ACTIONS)}
    assert len(keys) == 7
    assert all(keys[pickle.loads(pickle.dumps(a))] == i for i, a in enumerate(ACTIONS))
    assert Action((0, 1, 0)) is Action.RIGHT


def test_front_is_north_and_right_is_east_in_metres():
    lat = Lattice()
    n0, e0, h0 = lat.to_metres(Pose(3, 3, 1))
    n1, e1, _ = lat.to_metres(Pose(3, 3, 1).moved(Action.FRONT))
    n2, e2, _ = lat.to_metres(Pose(3, 3, 1).moved(Action.RIGHT))
    _, _, h3 = lat.to_metres(Pose(3, 3, 1).moved(Action.UP))
    assert (n1 - n0, e1 - e0) == pytest.approx((3.125, 0.0))
    assert (n2 - n0, e2 - e0) == pytest.approx((0.0, 3.125))
    assert h3 - h0 == pytest.approx(lat.level_spacing_m)


def test_nearest_pose_inverts_to_metres_and_clamps():
    lat = Lattice()
    for pose in (Pose(0, 0, 0), Pose(7, 12, 3), Pose(16, 16, 5)):
        n, e, h = lat.to_metres(pose)
        assert lat.nearest_pose(n + 0.4, e - 0.4, h + 0.5) == pose
    assert lat.nearest_pose(-10, 99, 500) == Pose(0, 16, 5)


def test_raster_rows_run_north_to_south():
    f = Field(50.0, 400)
    rows, cols = f.rows_cols_inside(49.9, 50.0, 0.0, 0.1)  # north-west corner
    assert (rows.start, cols.start) == (0, 0)
    rows, _ = f.rows_cols_inside(0.0, 0.1, 0.0, 0.1)  # south edge
    assert rows.start == 399
    north, east = f.cell_centres_m()
    assert north[0] > north[-1] and east[0] < east[-1]


@pytest.mark.parametrize("fov", [30.0, 46.0, 60.0])
def test_footprint_side_at_each_level(fov):
    lat = Lattice()
    sensor = SensorModel(fov_deg=fov)
    centre = lat.to_metres(Pose(8, 8, 0))[:2]
    for level, h in enumerate(lat.altitudes_m()):
        side = sensor.footprint_side_m(h)
        assert side == pytest.approx(2 * h * math.tan(math.radians(fov) / 2))
        rows, cols = sensor.footprint(lat.field, *centre, h)
        n_rows, n_cols = rows.stop - rows.start, cols.stop - cols.start
        expect = side / lat.field.cell_m
        if side < lat.field.size_m:
            assert abs(n_rows - expect) <= 1.0 and abs(n_cols - expect) <= 1.0, level
            assert n_rows == n_cols


def test_footprint_is_clipped_at_the_field_border():
    lat = Lattice()
    sensor = SensorModel(fov_deg=30.0)
    h = lat.altitude_m(3)
    full = sensor.footprint(lat.field, 25.0, 25.0, h)
    corner = sensor.footprint(lat.field, 0.0, 0.0, h)  # south-west corner
    n_full = full[0].stop - full[0].start
    rows, cols = corner
    assert rows.stop == 400 and cols.start == 0
    assert abs((rows.stop - rows.start) - n_full / 2) <= 1
    assert abs((cols.stop - cols.start) - n_full / 2) <= 1
    outside = sensor.footprint(lat.field, -100.0, -100.0, h)
    assert outside[0].stop == outside[0].start or outside[1].stop == outside[1].start


def test_footprint_cells_are_those_whose_centres_fall_inside():
    f = Field(10.0, 10)  # 1 m cells, centres at .5
    rows, cols = f.rows_cols_inside(2.5, 4.5, 0.5, 0.5)
    # north 2.5..4.5 inclusive: centres 2.5, 3.5, 4.5 -> rows 7, 6, 5
    assert (rows.start, rows.stop) == (5, 8)
    assert (cols.start, cols.stop) == (0, 1)
