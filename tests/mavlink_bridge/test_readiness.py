"""The vehicle's own word on arming: pre-arm bit, EKF flags, its PreArm lines."""

from mavlink_bridge.dialect import mav
from mavlink_bridge.readiness import Readiness, prearm_text

PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK
GYRO = mav.MAV_SYS_STATUS_SENSOR_3D_GYRO


def sys_status(present, health):
    return mav.MAVLink_sys_status_message(
        present, present, health, 0, 12000, -1, 100, 0, 0, 0, 0, 0, 0
    )


def ekf(flags):
    return mav.MAVLink_ekf_status_report_message(flags, 0.1, 0.1, 0.1, 0.1, 0.0)


def test_nothing_reported_holds_nothing_back():
    r = Readiness()
    r.hear("SYS_STATUS", sys_status(GYRO, GYRO))  # no pre-arm bit at all
    assert r.prearm_ok is None and r.missing([]) == []


def test_failing_prearm_checks_are_missing_with_the_vehicles_words():
    r = Readiness()
    r.hear("SYS_STATUS", sys_status(GYRO | PREARM, GYRO))
    texts = ["PreArm: Gyros not healthy", "EKF2 IMU0 tilt alignment complete"]
    (line,) = r.missing(texts)
    assert "pre-arm checks" in line and "'PreArm: Gyros not healthy'" in line
    r.hear("SYS_STATUS", sys_status(GYRO | PREARM, GYRO | PREARM))
    assert r.prearm_ok is True and r.missing(texts) == []


def test_an_ekf_without_absolute_position_is_missing_until_it_has_one():
    r = Readiness()
    r.hear("EKF_STATUS_REPORT", ekf(0xA5))  # attitude, vertical: SITL before the GPS is used
    (line,) = r.missing([])
    assert "0xa5" in line and "not using the GPS" in line
    r.hear("EKF_STATUS_REPORT", ekf(0x3FF & ~mav.EKF_CONST_POS_MODE))
    assert r.missing([]) == []
    r.hear("EKF_STATUS_REPORT", ekf(mav.EKF_POS_HORIZ_ABS | mav.EKF_CONST_POS_MODE))
    assert len(r.missing([])) == 1  # constant-position mode: no position really


def test_the_latest_prearm_line_is_quoted():
    assert prearm_text(["PreArm: A", "Arming motors", "PreArm: B", "hello"]) == "PreArm: B"
    assert prearm_text(["Arming denied: Resolve system health failures first"]).startswith(
        "Arming denied"
    )
    assert prearm_text(["EKF2 IMU0 is using GPS"]) == ""
