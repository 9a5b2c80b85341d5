"""The pose → MAVLink 2 mapping of the autopilot bridge (train.runtime.bridge; docs/autopilot.md):
pure functions of aerloc's pose_t and odometry_t into GPS_INPUT and GLOBAL_POSITION_SENSOR fields,
tested without sockets. A position is a fix only while the node says converged and every field
it rests on is finite and in range."""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

# MAVLink 2 for every message: pymavlink picks its wire version from this variable when mavutil
# is first imported, so it is set before that import (a caller's MAVLINK20=1 is kept).
os.environ["MAVLINK20"] = "1"
os.environ.pop("MAVLINK09", None)
from pymavlink import mavutil  # noqa: E402,F401 (the bridge connects through it: imported here, after MAVLINK20)
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

# GPS_INPUT's horizontal dilution of precision is unitless: accuracy = HDOP × UERE. Dividing the
# pose's accuracy by a typical single-frequency GPS user-equivalent range error makes an HDOP
# mean to the autopilot what it would mean from a GPS receiver (HDOP 1 ≈ 5 m).
UERE_M = 5.0
HDOP_MAX = 655.0  # ArduPilot stores HDOP × 100 in a uint16; beyond this it would wrap
UNKNOWN_DOP = 65535.0  # GPS_INPUT: "if unknown, set to UINT16_MAX"
# aerloc sees no satellites; the autopilots only compare the count with a minimum (ArduPilot's
# EKF3 GPS check wants ≥ 6), so a fix says 10 and no fix says 0.
SATELLITES_WITH_FIX = 10
FIX_3D = 3       # GPS_INPUT fix_type: 3D fix
NO_FIX = 1       # GPS_INPUT fix_type 0-1: no fix (1 = GPS_FIX_TYPE_NO_FIX: a receiver without a fix)
YAW_NOT_AVAILABLE = 0  # GPS_INPUT yaw: 0 = not available, 36000 = north
INT32_MAX = 2**31 - 1  # GLOBAL_POSITION_SENSOR lat/lon: invalid
GPS_EPOCH_UNIX_S = 315_964_800  # 1980-01-06T00:00:00Z
GPS_LEAP_S = 18  # GPS time − UTC since 2017-01-01 (no leap second since)
WEEK_MS = 7 * 86_400_000

IGNORE_ALL = (mavlink.GPS_INPUT_IGNORE_FLAG_ALT | mavlink.GPS_INPUT_IGNORE_FLAG_HDOP
              | mavlink.GPS_INPUT_IGNORE_FLAG_VDOP | mavlink.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ
              | mavlink.GPS_INPUT_IGNORE_FLAG_VEL_VERT | mavlink.GPS_INPUT_IGNORE_FLAG_SPEED_ACCURACY
              | mavlink.GPS_INPUT_IGNORE_FLAG_HORIZONTAL_ACCURACY | mavlink.GPS_INPUT_IGNORE_FLAG_VERTICAL_ACCURACY)


@dataclass(frozen=True)
class MappingConfig:
    """What the mapping needs beyond the messages (command-line options of the same names)."""
    altitude_m: float | None = None           # AMSL altitude to report; None: altitude not provided
    altitude_accuracy_m: float | None = None  # its standard deviation; None: not provided
    gps_id: int = 0                           # GPS_INPUT gps_id (ArduPilot GPS instance)
    sensor_id: int = 1                        # GLOBAL_POSITION_SENSOR id (PX4 EKF2_AGP0_ID)
    target_system: int = 0                    # GLOBAL_POSITION_SENSOR target (0: broadcast)
    target_component: int = 0
    max_yaw_std_deg: float = 15.0             # yaw (and so velocity) only below this 1-σ
    max_interval_s: float = 2.0               # velocity only over frame intervals up to this
    velocity: bool = True                     # False: never send velocity


# ---- conversions --------------------------------------------------------------------------

def deg_e7(degrees: float) -> int:
    """Degrees → MAVLink degE7, rounded to the nearest (truncation would bias negative
    longitudes by up to 1e-7° away from the pose)."""
    return int(round(degrees * 1e7))


def heading_cdeg(yaw_enu: float) -> int:
    """ENU yaw (radians, counter-clockwise from east) → GPS_INPUT yaw: centidegrees clockwise from
    north in 1..36000, where 36000 is north (0 means "not available", so north may not be 0)."""
    heading = round(math.degrees(math.pi / 2 - yaw_enu) * 100.0) % 36000
    return 36000 if heading == 0 else int(heading)


def horizontal_accuracy_m(covariance) -> float:
    """1-σ horizontal position error from the pose covariance: sqrt(σx² + σy²) (DRMS), the
    quantity PX4 itself reports as eph."""
    return math.sqrt(covariance[0][0] + covariance[1][1])


def yaw_std_deg(covariance) -> float:
    return math.degrees(math.sqrt(covariance[2][2]))


def gps_week_time(utime: int) -> tuple[int, int]:
    """Unix µs (UTC) → (GPS week, ms of week); (0, 0) before the GPS epoch (a clock not on UTC)."""
    gps_ms = utime // 1000 - GPS_EPOCH_UNIX_S * 1000 + GPS_LEAP_S * 1000
    if gps_ms < 0:
        return 0, 0
    return int(gps_ms // WEEK_MS), int(gps_ms % WEEK_MS)


def no_fix_reason(pose) -> str | None:
    """Why `pose` may not be offered as a fix (None: it may). The node already publishes only
    finite, in-range fields with converged false when one is not (docs/reliability.md §5); the
    bridge checks again because it may listen to any publisher."""
    if not pose.converged:
        return "not converged"
    values = [pose.latitude, pose.longitude, pose.yaw, pose.x, pose.y] + [v for row in pose.covariance for v in row]
    if not all(math.isfinite(v) for v in values):
        return "non-finite field"
    if abs(pose.latitude) > 90.0 or abs(pose.longitude) > 180.0:
        return "latitude/longitude out of range"
    if pose.covariance[0][0] < 0 or pose.covariance[1][1] < 0 or pose.covariance[2][2] < 0:
        return "negative variance"
    if pose.utime <= 0:
        return "no timestamp"
    return None


def yaw_usable(pose, config: MappingConfig) -> bool:
    """Whether the pose's yaw is good enough to send (call only for a pose that has a fix)."""
    return yaw_std_deg(pose.covariance) <= config.max_yaw_std_deg


def velocity_ned(pose, odometry, interval_s: float | None, config: MappingConfig) -> tuple[float, float] | None:
    """Horizontal velocity (north, east) in m/s from the frame's odometry, or None when it cannot
    be given honestly: no odometry for this frame, odometry invalid or non-finite, no previous
    frame or an interval outside (0, max_interval_s], or a yaw not good enough to rotate it.

    The odometry is the displacement (forward, left) in the body frame of the previous frame
    (docs/conventions.md), so it is rotated by the yaw at that frame, yaw − dyaw, into ENU
    (east = x, north = y) and divided by the frame interval."""
    if not config.velocity or odometry is None or interval_s is None:
        return None
    if odometry.utime != pose.utime or not odometry.valid:
        return None
    if not all(math.isfinite(v) for v in (odometry.forward, odometry.left, odometry.dyaw)):
        return None
    if not (0.0 < interval_s <= config.max_interval_s) or not yaw_usable(pose, config):
        return None
    yaw_previous = pose.yaw - odometry.dyaw
    c, s = math.cos(yaw_previous), math.sin(yaw_previous)
    east = (c * odometry.forward - s * odometry.left) / interval_s
    north = (s * odometry.forward + c * odometry.left) / interval_s
    return north, east


# ---- the two position messages, as keyword arguments of pymavlink's encoders ---------------

def gps_input_fields(pose, odometry=None, interval_s: float | None = None,
                     config: MappingConfig = MappingConfig()) -> dict:
    """GPS_INPUT (232) for ``pose``: keyword arguments of ``MAVLink.gps_input_encode``."""
    week, week_ms = gps_week_time(pose.utime)
    fields = dict(time_usec=max(int(pose.utime), 0), gps_id=config.gps_id, time_week_ms=week_ms,
                  time_week=week, alt=0.0, hdop=UNKNOWN_DOP, vdop=UNKNOWN_DOP, vn=0.0, ve=0.0, vd=0.0,
                  speed_accuracy=0.0, horiz_accuracy=0.0, vert_accuracy=0.0)
    if no_fix_reason(pose) is not None:
        # "No fix" and nothing else: a receiver without a fix reports no position either.
        return dict(fields, ignore_flags=IGNORE_ALL, fix_type=NO_FIX, lat=0, lon=0, satellites_visible=0,
                    yaw=YAW_NOT_AVAILABLE)
    # Never provided: vertical velocity, VDOP, speed accuracy (the odometry has no uncertainty).
    ignore = (mavlink.GPS_INPUT_IGNORE_FLAG_VDOP | mavlink.GPS_INPUT_IGNORE_FLAG_VEL_VERT
              | mavlink.GPS_INPUT_IGNORE_FLAG_SPEED_ACCURACY)
    accuracy = horizontal_accuracy_m(pose.covariance)
    fields.update(horiz_accuracy=accuracy, hdop=min(accuracy / UERE_M, HDOP_MAX))
    if config.altitude_m is None:
        ignore |= mavlink.GPS_INPUT_IGNORE_FLAG_ALT
    else:
        fields["alt"] = config.altitude_m
    if config.altitude_accuracy_m is None:
        ignore |= mavlink.GPS_INPUT_IGNORE_FLAG_VERTICAL_ACCURACY
    else:
        fields["vert_accuracy"] = config.altitude_accuracy_m
    velocity = velocity_ned(pose, odometry, interval_s, config)
    if velocity is None:
        ignore |= mavlink.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ
    else:
        fields["vn"], fields["ve"] = velocity
    yaw = heading_cdeg(pose.yaw) if yaw_usable(pose, config) else YAW_NOT_AVAILABLE
    return dict(fields, ignore_flags=ignore, fix_type=FIX_3D, lat=deg_e7(pose.latitude), lon=deg_e7(pose.longitude),
                satellites_visible=SATELLITES_WITH_FIX, yaw=yaw)


def global_position_sensor_fields(pose, processing_time_us: int = 0,
                                  config: MappingConfig = MappingConfig()) -> dict:
    """GLOBAL_POSITION_SENSOR (296) for ``pose``: keyword arguments of its pymavlink encoder.

    time_usec − processing_time is the frame's capture time (the message defines time_usec as
    the time of transmission and processing_time as exposure → transmission): the loop passes the
    measured processing time when the frame's utime is on this computer's clock, 0 otherwise (a
    replayed log), so the receiver recovers the frame time either way. Unknown values carry the
    message's own invalid markers: NaN for alt, alt_ellipsoid, eph and epv, INT32_MAX for lat/lon.
    """
    processing_time_us = int(min(max(processing_time_us, 0), 2**32 - 1))
    nan = float("nan")
    fields = dict(target_system=config.target_system, target_component=config.target_component, id=config.sensor_id,
                  time_usec=max(int(pose.utime), 0) + processing_time_us, processing_time=processing_time_us,
                  source=mavlink.GLOBAL_POSITION_SRC_VISION, alt_ellipsoid=nan,
                  alt=nan if config.altitude_m is None else config.altitude_m,
                  epv=nan if config.altitude_accuracy_m is None else config.altitude_accuracy_m)
    if no_fix_reason(pose) is not None:
        return dict(fields, flags=mavlink.GLOBAL_POSITION_UNHEALTHY, lat=INT32_MAX, lon=INT32_MAX, eph=nan)
    return dict(fields, flags=0, lat=deg_e7(pose.latitude), lon=deg_e7(pose.longitude),
                eph=horizontal_accuracy_m(pose.covariance))

