"""train.runtime.mavlink: the pose → MAVLink mapping, without sockets (the bridge's loop is
test_bridge.py, the end-to-end test over UDP tests/integration/test_mavlink_end_to_end.py)."""
import math

import pytest

from train.runtime import mavlink as mapping
from train.runtime.mavlink import MappingConfig, mavlink
from train.runtime.messages import aerloc

F = mavlink  # the GPS_INPUT_IGNORE_FLAG_* constants
UTIME = 1_704_067_200_000_000  # 2024-01-01T00:00:00Z


def pose(converged=True, lat=40.7040475, lon=-74.0151127, yaw=math.pi / 2, sx=3.0, sy=4.0, syaw_deg=2.0, utime=UTIME):
    p = aerloc.pose_t()
    p.utime, p.latitude, p.longitude, p.yaw, p.x, p.y = utime, lat, lon, yaw, 583_000.0, 4_506_000.0
    p.covariance = [[sx * sx, 0.5, 0.0], [0.5, sy * sy, 0.0], [0.0, 0.0, math.radians(syaw_deg) ** 2]]
    p.effective_particles, p.particles, p.converged = 1000.0, 5000, converged
    return p


def odometry(forward=10.0, left=0.0, dyaw=0.0, valid=True, utime=UTIME):
    o = aerloc.odometry_t()
    o.utime, o.valid, o.forward, o.left, o.dyaw, o.matches, o.inliers = utime, valid, forward, left, dyaw, 100, 80
    return o


@pytest.mark.parametrize("yaw, cdeg", [(0.0, 9000), (math.pi / 2, 36000), (math.pi, 27000), (-math.pi, 27000),
                                       (-math.pi / 2, 18000), (math.pi / 4, 4500), (3 * math.pi / 4, 31500)])
def test_enu_yaw_becomes_heading_clockwise_from_north(yaw, cdeg):
    assert mapping.heading_cdeg(yaw) == cdeg


def test_north_is_36000_never_0_which_means_not_available():
    assert mapping.heading_cdeg(math.pi / 2 + 1e-9) == 36000      # a hair west of north, rounds to north
    assert mapping.heading_cdeg(math.pi / 2 - math.radians(0.01)) == 1  # 0.01° east of north
    assert mapping.heading_cdeg(math.pi / 2 + math.radians(0.01)) == 35999
    assert mapping.heading_cdeg(math.pi / 2 + 2 * math.pi) == 36000


@pytest.mark.parametrize("degrees, e7", [(40.712345649, 407123456), (40.71234565000001, 407123457),
                                         (-74.00000005001, -740000001), (-74.0000000499, -740000000),
                                         (0.0, 0), (-180.0, -1800000000)])
def test_deg_e7_rounds_to_nearest_both_signs(degrees, e7):
    assert mapping.deg_e7(degrees) == e7


def test_accuracy_and_hdop_from_the_covariance():
    fields = mapping.gps_input_fields(pose(sx=3.0, sy=4.0))
    assert fields["horiz_accuracy"] == pytest.approx(5.0)      # sqrt(9 + 16); off-diagonal ignored
    assert fields["hdop"] == pytest.approx(5.0 / mapping.UERE_M)
    assert mapping.gps_input_fields(pose(sx=4000.0, sy=4000.0))["hdop"] == mapping.HDOP_MAX  # a uint16 ×100 at ArduPilot
    sensor = mapping.global_position_sensor_fields(pose(sx=6.0, sy=8.0))
    assert sensor["eph"] == pytest.approx(10.0) and sensor["flags"] == 0


def test_fix_only_while_converged():
    fix = mapping.gps_input_fields(pose(converged=True), odometry(), 1.0)
    assert fix["fix_type"] == 3 and fix["satellites_visible"] == mapping.SATELLITES_WITH_FIX
    assert (fix["lat"], fix["lon"]) == (407040475, -740151127) and fix["yaw"] == 36000
    lost = mapping.gps_input_fields(pose(converged=False), odometry(), 1.0)
    assert lost["fix_type"] in (0, 1) and lost["ignore_flags"] == mapping.IGNORE_ALL
    assert (lost["lat"], lost["lon"], lost["yaw"], lost["satellites_visible"]) == (0, 0, 0, 0)
    sensor = mapping.global_position_sensor_fields(pose(converged=False))
    assert sensor["flags"] == mavlink.GLOBAL_POSITION_UNHEALTHY
    assert sensor["lat"] == sensor["lon"] == mapping.INT32_MAX and math.isnan(sensor["eph"])


@pytest.mark.parametrize("field, value", [("latitude", float("nan")), ("longitude", float("inf")), ("yaw", float("nan")),
                                          ("x", float("-inf")), ("latitude", 90.5), ("longitude", -180.5)])
def test_a_converged_pose_with_a_bad_field_is_sent_as_no_fix(field, value):
    p = pose()
    setattr(p, field, value)
    fields = mapping.gps_input_fields(p, odometry(), 1.0)
    assert fields["fix_type"] == 1 and fields["ignore_flags"] == mapping.IGNORE_ALL
    assert all(math.isfinite(v) for v in fields.values())
    assert mapping.global_position_sensor_fields(p)["lat"] == mapping.INT32_MAX


def test_a_non_finite_covariance_is_no_fix():
    p = pose()
    p.covariance = [[float("nan"), 0, 0], [0, 1, 0], [0, 0, 1]]
    assert mapping.gps_input_fields(p)["fix_type"] == 1


def test_ignore_flags_say_what_is_not_provided():
    fields = mapping.gps_input_fields(pose(), odometry(), 1.0)
    never = F.GPS_INPUT_IGNORE_FLAG_VDOP | F.GPS_INPUT_IGNORE_FLAG_VEL_VERT | F.GPS_INPUT_IGNORE_FLAG_SPEED_ACCURACY
    no_altitude = F.GPS_INPUT_IGNORE_FLAG_ALT | F.GPS_INPUT_IGNORE_FLAG_VERTICAL_ACCURACY
    assert fields["ignore_flags"] == never | no_altitude
    assert fields["vdop"] == mapping.UNKNOWN_DOP
    with_altitude = mapping.gps_input_fields(pose(), odometry(), 1.0, MappingConfig(altitude_m=120.0, altitude_accuracy_m=3.0))
    assert with_altitude["ignore_flags"] == never and (with_altitude["alt"], with_altitude["vert_accuracy"]) == (120.0, 3.0)
    sensor = mapping.global_position_sensor_fields(pose(), 0, MappingConfig(altitude_m=120.0, altitude_accuracy_m=3.0))
    assert (sensor["alt"], sensor["epv"]) == (120.0, 3.0) and math.isnan(sensor["alt_ellipsoid"])
    sensor = mapping.global_position_sensor_fields(pose())
    assert math.isnan(sensor["alt"]) and math.isnan(sensor["epv"])  # the message's own "invalid"


@pytest.mark.parametrize("case", ["no odometry", "invalid", "other frame", "first frame", "long gap", "yaw unsure",
                                  "disabled", "nan odometry"])
def test_velocity_is_flagged_ignored_when_it_cannot_be_given(case):
    p, o, interval, config = pose(), odometry(), 1.0, MappingConfig()
    if case == "no odometry":
        o = None
    elif case == "invalid":
        o = odometry(valid=False)
    elif case == "other frame":
        o = odometry(utime=UTIME - 1_000_000)
    elif case == "first frame":
        interval = None
    elif case == "long gap":
        interval = 2.5
    elif case == "yaw unsure":
        p = pose(syaw_deg=20.0)
    elif case == "disabled":
        config = MappingConfig(velocity=False)
    elif case == "nan odometry":
        o = odometry(forward=float("nan"))
    fields = mapping.gps_input_fields(p, o, interval, config)
    assert fields["fix_type"] == 3 and fields["ignore_flags"] & F.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ
    assert (fields["vn"], fields["ve"]) == (0.0, 0.0)
    if case == "yaw unsure":
        assert fields["yaw"] == 0  # "not available", rather than a heading the filter does not know


@pytest.mark.parametrize("yaw, dyaw, forward, left, interval, north, east", [
    (math.pi / 2, 0.0, 10.0, 0.0, 1.0, 10.0, 0.0),     # flying north
    (0.0, 0.0, 10.0, 0.0, 1.0, 0.0, 10.0),             # flying east
    (0.0, 0.0, 0.0, 5.0, 1.0, 5.0, 0.0),               # facing east, sliding left = north
    (math.pi, 0.0, 4.0, 0.0, 0.5, 0.0, -8.0),          # west, half-second frames
    (math.pi / 2, math.pi / 2, 10.0, 0.0, 1.0, 0.0, 10.0),  # turned left from east: moved east in frame t-1
])
def test_odometry_velocity_rotated_into_ned(yaw, dyaw, forward, left, interval, north, east):
    fields = mapping.gps_input_fields(pose(yaw=yaw), odometry(forward, left, dyaw), interval)
    assert not fields["ignore_flags"] & F.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ
    assert fields["vn"] == pytest.approx(north, abs=1e-9) and fields["ve"] == pytest.approx(east, abs=1e-9)
    assert fields["vd"] == 0.0 and fields["ignore_flags"] & F.GPS_INPUT_IGNORE_FLAG_VEL_VERT


def test_gps_week_time_of_the_frame():
    # 2024-01-01 was a Monday: one day and the 18 leap seconds into GPS week 2295.
    assert mapping.gps_week_time(UTIME) == (2295, 86_418_000)
    assert mapping.gps_week_time(1_000_000) == (0, 0)  # a clock that is not UTC: no GPS time claimed
    fields = mapping.gps_input_fields(pose())
    assert (fields["time_week"], fields["time_week_ms"], fields["time_usec"]) == (2295, 86_418_000, UTIME)


def test_global_position_sensor_time_recovers_the_frame_time():
    fields = mapping.global_position_sensor_fields(pose(), processing_time_us=35_000)
    assert fields["time_usec"] - fields["processing_time"] == UTIME and fields["processing_time"] == 35_000
    assert fields["source"] == mavlink.GLOBAL_POSITION_SRC_VISION
