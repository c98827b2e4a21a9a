import numpy as np
import pytest

from autonomy.lattice import Field
from autonomy.sensor import SensorModel
from lattice_sim.camera import VirtualCamera


def test_observation_flips_cells_at_the_altitude_error_rate():
    field = Field(50.0, 400)
    sensor = SensorModel(fov_deg=60.0)
    terrain = (np.random.default_rng(0).random((400, 400)) < 0.5).astype(np.uint8)
    cam = VirtualCamera(terrain, field, sensor)
    rng = np.random.default_rng(1)
    for h in (5.4, 21.65, 32.5):
        obs = cam.observe(25.0, 25.0, h, rng=rng)
        truth = terrain[obs.rows, obs.cols]
        flipped = np.mean(obs.z != truth)
        assert flipped == pytest.approx(sensor.error_rate(h), abs=4 / np.sqrt(truth.size))
        assert obs.z.dtype == np.uint8 and obs.altitude_m == h


def test_asymmetric_rates_flip_each_class_at_its_own_rate():
    field = Field(50.0, 200)
    alts = (10.0,)
    sensor = SensorModel(
        fov_deg=120.0,
        level_altitudes_m=alts,
        false_positive_rates=(0.05,),
        false_negative_rates=(0.3,),
    )
    terrain = np.zeros((200, 200), dtype=np.uint8)
    terrain[:, 100:] = 1
    obs = VirtualCamera(terrain, field, sensor).observe(
        25.0, 25.0, 10.0, rng=np.random.default_rng(2)
    )
    truth = terrain[obs.rows, obs.cols]
    assert np.mean(obs.z[truth == 0]) == pytest.approx(0.05, abs=0.01)
    assert np.mean(obs.z[truth == 1] == 0) == pytest.approx(0.3, abs=0.02)


def test_camera_refuses_a_terrain_of_the_wrong_size():
    with pytest.raises(ValueError, match="does not match"):
        VirtualCamera(np.zeros((10, 10)), Field(50.0, 400), SensorModel())
