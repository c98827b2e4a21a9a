import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mavlink_bridge.frames import Anchor, parse_url

ZURICH = Anchor(47.397742, 8.545594, 488.0)


def test_a_hundred_metres_north_and_east_by_hand():
    lat, lon, alt = ZURICH.to_geodetic(100.0, 0.0, 10.0)
    # 100 m of meridian arc at 47.4° is 0.000899 deg (WGS-84 radius of curvature 6 367 km).
    assert lat - ZURICH.lat_deg == pytest.approx(100.0 / 111_160.0, rel=2e-3)
    assert lon == pytest.approx(ZURICH.lon_deg, abs=1e-9)
    assert alt == pytest.approx(498.0, abs=1e-3)
    _, lon_e, _ = ZURICH.to_geodetic(0.0, 100.0, 0.0)
    metres_per_deg_lon = 111_320.0 * math.cos(math.radians(ZURICH.lat_deg))
    assert lon_e - ZURICH.lon_deg == pytest.approx(100.0 / metres_per_deg_lon, rel=3e-3)


@given(st.floats(-2000, 2000), st.floats(-2000, 2000), st.floats(-50, 500))
def test_round_trip_to_the_millimetre(north, east, up):
    back = ZURICH.to_local(*ZURICH.to_geodetic(north, east, up))
    assert back == pytest.approx((north, east, up), abs=1e-3)


def test_anchor_is_validated():
    with pytest.raises(ValueError, match=r"lat_deg must be in \[-90, 90\], got 91.0"):
        Anchor(91.0, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"lon_deg must be in \[-180, 180\], got -180.5"):
        Anchor(0.0, -180.5, 0.0)


@pytest.mark.parametrize(
    ("url", "pymavlink", "mavsdk"),
    [
        ("udpin:0.0.0.0:14540", "udpin:0.0.0.0:14540", "udpin://0.0.0.0:14540"),
        ("udpin://0.0.0.0:14540", "udpin:0.0.0.0:14540", "udpin://0.0.0.0:14540"),
        ("udp://:14540", "udpin:127.0.0.1:14540", "udpin://127.0.0.1:14540"),  # loopback
        ("udpin://:14540", "udpin:127.0.0.1:14540", "udpin://127.0.0.1:14540"),
        ("tcpin::5760", "tcpin:127.0.0.1:5760", "tcpin://127.0.0.1:5760"),
        ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14550", "udpout://127.0.0.1:14550"),
        ("tcp:127.0.0.1:5760", "tcp:127.0.0.1:5760", "tcp://127.0.0.1:5760"),
        ("serial:///dev/ttyUSB0:57600", "/dev/ttyUSB0", "serial:///dev/ttyUSB0:57600"),
    ],
)
def test_both_url_spellings_for_both_backends(url, pymavlink, mavsdk):
    parsed = parse_url(url)
    assert parsed.pymavlink == pymavlink and parsed.mavsdk == mavsdk


@pytest.mark.parametrize(
    "url", ["14540", "udpin:0.0.0.0", "http://x:80", "udpin:x:port", "serial::57600"]
)
def test_bad_urls_name_the_url_and_the_accepted_forms(url):
    with pytest.raises(ValueError) as info:
        parse_url(url)
    message = str(info.value)
    assert message.startswith(f"connection URL {url!r}: expected SCHEME:HOST:PORT or ")
    assert "SCHEME://HOST:PORT" in message
    assert "SCHEME one of udpin, udpout, udp, tcp, tcpin, serial" in message
    for example in ("udpin://127.0.0.1:14540", "tcp:127.0.0.1:5760", "serial:///dev/ttyUSB0:57600"):
        assert example in message


@pytest.mark.parametrize("port", [0, 65536, 99999])
def test_a_port_out_of_range_is_named_with_the_range(port):
    with pytest.raises(ValueError) as info:
        parse_url(f"udpin:x:{port}")
    assert str(info.value) == f"connection URL 'udpin:x:{port}': port {port} is not in 1..65535"
