"""Home and the local frame; what importing the package costs."""

import os
import subprocess
import sys

import numpy as np
import pytest

import lattice_sim.stub_vehicle as package
from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME, GeoPoint, LocalFrame


def test_px4_sitls_home_is_exported_by_the_package():
    assert package.PX4_SITL_HOME is PX4_SITL_HOME
    assert PX4_SITL_HOME == (47.397742, 8.545594, 488.0)
    lat, lon, alt = PX4_SITL_HOME
    assert (lat, lon, alt) == (PX4_SITL_HOME.lat_deg, PX4_SITL_HOME.lon_deg, 488.0)


def test_local_and_geodetic_positions_round_trip():
    frame = LocalFrame(PX4_SITL_HOME)
    assert frame.to_geodetic(np.zeros(3)) == pytest.approx(PX4_SITL_HOME)
    north = frame.to_geodetic(np.array([100.0, 0.0, -10.0]))
    assert isinstance(north, GeoPoint) and north.alt_amsl_m == pytest.approx(498.0, abs=1e-3)
    assert north.lat_deg > PX4_SITL_HOME.lat_deg and north.lon_deg == pytest.approx(8.545594)
    back = frame.to_ned(*north)
    np.testing.assert_allclose(back, [100.0, 0.0, -10.0], atol=1e-6)


def test_importing_the_package_needs_no_pymavlink_and_the_vehicle_sets_no_mavlink20():
    code = (
        "import os, sys; import lattice_sim.stub_vehicle as p; p.PX4_SITL_HOME;"
        "light = not any(m.startswith('pymavlink') for m in sys.modules);"
        "import lattice_sim.stub_vehicle.vehicle;"
        "print(light, os.environ.get('MAVLINK20'))"
    )
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK20"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "None"]
