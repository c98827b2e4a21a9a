"""The parameter protocol: list, read by index or name, set."""

from lattice_sim.stub_vehicle.params import ParamProtocol
from mavlink_bridge.dialect import mav


def values(sent):
    return [(m.param_id, m.param_value, m.param_index, m.param_count) for m in sent]


def test_list_read_and_set(make_autopilot):
    ap, sent, _ = make_autopilot("ardupilot")
    params = ParamProtocol(ap, sent.append)
    params.request_list(mav.MAVLink_param_request_list_message(1, 1))
    assert values(sent) == [
        ("RTL_ALT", 3000.0, 0, 4),
        ("WPNAV_SPEED", 500.0, 1, 4),
        ("PILOT_TKOFF_ALT", 250.0, 2, 4),
        ("DISARM_DELAY", 10.0, 3, 4),
    ]
    sent.clear()
    params.request_read(mav.MAVLink_param_request_read_message(1, 1, b"", 2))
    params.request_read(mav.MAVLink_param_request_read_message(1, 1, b"RTL_ALT", -1))
    params.request_read(mav.MAVLink_param_request_read_message(1, 1, b"", 9))  # no such index
    params.request_read(mav.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    assert values(sent) == [("PILOT_TKOFF_ALT", 250.0, 2, 4), ("RTL_ALT", 3000.0, 0, 4)]
    sent.clear()
    params.set(mav.MAVLink_param_set_message(1, 1, b"PILOT_TKOFF_ALT", 600.0, 9))
    params.set(mav.MAVLink_param_set_message(1, 1, b"PILOT_TKOFF_ALT", float("nan"), 9))
    params.set(mav.MAVLink_param_set_message(1, 1, b"NOPE", 1.0, 9))
    assert values(sent) == [("PILOT_TKOFF_ALT", 600.0, 2, 4)]
    assert ap.params["PILOT_TKOFF_ALT"] == 600.0
    assert all(m.param_type == mav.MAV_PARAM_TYPE_REAL32 for m in sent)


def test_px4s_speed_parameter_limits_the_vehicle(make_autopilot):
    ap, sent, _ = make_autopilot("px4")
    ParamProtocol(ap, sent.append).set(
        mav.MAVLink_param_set_message(1, 1, b"MPC_XY_VEL_MAX", 3.5, 9)
    )
    assert ap.kin.limits.horizontal_speed_m_s == 3.5
    assert values(sent) == [("MPC_XY_VEL_MAX", 3.5, 2, 5)]
