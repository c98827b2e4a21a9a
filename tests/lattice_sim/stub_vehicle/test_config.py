"""StubConfig: defaults, derived values, validation."""

import pytest

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.flavours import Setting
from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME
from lattice_sim.stub_vehicle.kinematics import Limits
from lattice_sim.stub_vehicle.link import Faults


def test_defaults_are_px4_sitls():
    c = StubConfig()
    assert (c.flavour, c.speedup, c.instance, c.system_id) == ("px4", 1.0, 0, 1)
    assert c.home == PX4_SITL_HOME == (47.397742, 8.545594, 488.0)
    assert (c.home_lat_deg, c.home_lon_deg, c.home_alt_amsl_m) == PX4_SITL_HOME
    assert c.endpoints == ("udpout:127.0.0.1:14540",)
    assert (c.takeoff_altitude_m, c.rtl_altitude_m, c.tick_s) == (2.5, 30.0, 0.005)
    assert (c.gcs_timeout_s, c.gcs_rtl_after_s, c.low_battery) == (5.0, 10.0, 0.15)
    assert c.limits == Limits() and c.faults == Faults()
    assert (c.gps_noise_m, c.wind_ned_m_s, c.gps_fix_after_s) == (0.0, (0.0, 0.0, 0.0), 0.0)
    assert (c.arm_refusal, c.set_mode_command) == ("", True)


def test_instances_and_endpoints():
    c = StubConfig(instance=3)
    assert c.system_id == 4 and c.endpoints == ("udpout:127.0.0.1:14543",)
    given = ("udpin:0.0.0.0:15000", "udpout:127.0.0.1:14550")
    assert StubConfig(connect=given).endpoints == given


def test_the_settings_parameters_start_from():
    c = StubConfig(takeoff_altitude_m=4.0, rtl_altitude_m=20.0, limits=Limits(3.0))
    assert c.settings == {
        Setting.TAKEOFF_ALT_M: 4.0,
        Setting.RTL_ALT_M: 20.0,
        Setting.HORIZONTAL_SPEED_M_S: 3.0,
    }


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"flavour": "inav"}, "flavour 'inav' is not one of px4, ardupilot"),
        ({"speedup": 0.0}, "speedup must be positive"),
        ({"gps_noise_m": -1.0}, "gps_noise_m must be >= 0"),
        ({"instance": 254}, r"instance must be in \[0, 253\]"),
    ],
)
def test_bad_values_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        StubConfig(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"loss_in": 1.5}, "loss_in must be in"), ({"latency_s": -0.1}, "latency_s must be")],
)
def test_bad_faults_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Faults(**kwargs)
