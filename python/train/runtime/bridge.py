"""aerloc_mavlink: aerloc's pose into an autopilot, over MAVLink 2 (issue 17; docs/autopilot.md).

    python -m train.mavlink_bridge --endpoint udpout:127.0.0.1:14550          # to a UDP peer
    python -m train.mavlink_bridge --endpoint /dev/ttyAMA0 --baud 921600      # to a serial port

Subscribes to aerloc.pose_t (AERLOC_POSE) and aerloc.odometry_t (AERLOC_ODOMETRY) and sends,
for every pose, with the camera frame's timestamp:
  - GPS_INPUT (232), for ArduPilot's GPS1_TYPE = 14 (MAVLink GPS);
  - GLOBAL_POSITION_SENSOR (296), PX4's auxiliary global position input;
and a HEARTBEAT at 1 Hz as an onboard component. Every message is encoded by pymavlink.

Honesty rules: a position is offered as a fix only while the node says converged and every field
it rests on is finite and in range; otherwise GPS_INPUT says "no fix" with every field flagged
ignored, and GLOBAL_POSITION_SENSOR says unhealthy with the protocol's invalid markers. Fields
aerloc does not measure (altitude unless configured, vertical velocity, speed accuracy, VDOP) are
flagged as not provided. The mapping is pure functions of the messages below (tested without
sockets); the LCM loop (`Bridge`, `main`) is at the end.
"""
from __future__ import annotations

import argparse
import math
import os
import select
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

# MAVLink 2 for every message: pymavlink picks its wire version from this variable when mavutil
# is first imported, so it is set before that import (a caller's MAVLINK20=1 is kept).
os.environ["MAVLINK20"] = "1"
os.environ.pop("MAVLINK09", None)
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

PROG = "aerloc_mavlink"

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


# ---- the LCM → MAVLink loop ---------------------------------------------------------------

class Bridge:
    """Turns the LCM messages it is handed into MAVLink messages written to ``connection``.

    The node publishes a frame's pose just before its odometry, so a pose waits (at most
    ``odometry_wait_s``) for the odometry of the same frame; a newer pose or the deadline sends
    it without velocity. The wait is part of the measured latency (receipt → sendto)."""

    def __init__(self, connection, config: MappingConfig, gps_input: bool = True, global_position: bool = True,
                 odometry_wait_s: float = 0.02):
        self.connection, self.config = connection, config
        self.gps_input, self.global_position = gps_input, global_position
        self.odometry_wait_s = odometry_wait_s
        self.pending = None          # (pose, receipt time ns) waiting for its odometry
        self.odometry = None         # the newest odometry_t
        self.previous_utime = None   # utime of the previous pose: the odometry's interval
        self.sent = self.fixes = 0
        self.latencies_ns: list[int] = []

    def on_pose(self, pose, receipt_ns: int) -> None:
        if self.pending is not None:
            self.send(*self.pending)
        if self.odometry is not None and self.odometry.utime == pose.utime:
            self.send(pose, receipt_ns)
        elif self.odometry_wait_s > 0 and self.config.velocity:
            self.pending = (pose, receipt_ns)
        else:
            self.send(pose, receipt_ns)

    def on_odometry(self, odometry) -> None:
        self.odometry = odometry
        if self.pending is not None and self.pending[0].utime == odometry.utime:
            self.send(*self.pending)

    def poll(self, now_ns: int) -> float | None:
        """Send a pose whose odometry is overdue; seconds until the next deadline (None: none)."""
        if self.pending is None:
            return None
        remaining = self.pending[1] / 1e9 + self.odometry_wait_s - now_ns / 1e9
        if remaining <= 0:
            self.send(*self.pending)
            return None
        return remaining

    def send(self, pose, receipt_ns: int) -> None:
        self.pending = None
        odometry = self.odometry if self.odometry is not None and self.odometry.utime == pose.utime else None
        interval_s = None
        if self.previous_utime is not None:
            interval_s = (pose.utime - self.previous_utime) / 1e6
        self.previous_utime = pose.utime
        mav = self.connection.mav
        if self.gps_input:
            mav.send(mav.gps_input_encode(**gps_input_fields(pose, odometry, interval_s, self.config)))
        if self.global_position:
            # Processing time only when the frame's utime is this computer's clock (live flight):
            # a replayed log's utimes are hours or years away from now.
            age_us = time.time_ns() // 1000 - pose.utime
            processing_us = age_us if 0 <= age_us < 60_000_000 else 0
            mav.send(mav.global_position_sensor_encode(
                **global_position_sensor_fields(pose, processing_us, self.config)))
        self.latencies_ns.append(time.monotonic_ns() - receipt_ns)
        self.sent += 1
        self.fixes += no_fix_reason(pose) is None

    def heartbeat(self) -> None:
        mav = self.connection.mav
        mav.send(mav.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                                      0, 0, mavlink.MAV_STATE_ACTIVE))

    def summary(self) -> str:
        line = f"{PROG}: poses sent {self.sent}, with a fix {self.fixes}"
        if self.latencies_ns:
            ordered = sorted(self.latencies_ns)
            pick = lambda q: ordered[min(len(ordered) - 1, int(q * len(ordered)))] / 1e6  # noqa: E731
            line += f"; latency receipt→sendto p50 {pick(0.5):.3f} ms, p99 {pick(0.99):.3f} ms"
        return line


def check_endpoint(endpoint: str) -> None:
    """Raise ValueError with a one-line reason when mavutil would not open ``endpoint`` as meant."""
    for prefix in ("udpout:", "udpin:", "udp:"):
        if endpoint.startswith(prefix):
            host, _, port = endpoint[len(prefix):].rpartition(":")
            if not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ValueError(f"--endpoint {endpoint!r}: expected {prefix}HOST:PORT with a port in 1..65535")
            return
    if ":" in endpoint and not endpoint.startswith("/"):
        raise ValueError(f"--endpoint {endpoint!r}: use udpout:HOST:PORT, udpin:HOST:PORT or a serial device path")
    if not Path(endpoint).exists():
        raise ValueError(f"--endpoint {endpoint!r}: no such serial device")


class OneLineParser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage + message is two lines: the project's rule is one
        raise ValueError(message)


def parse_args(argv):
    parser = OneLineParser(prog=PROG, description=__doc__.splitlines()[0],
                                     epilog="Parameters for ArduPilot and PX4: docs/autopilot.md")
    parser.add_argument("--endpoint", required=True,
                        help="udpout:HOST:PORT (send to), udpin:HOST:PORT (listen; reply to who writes) "
                             "or a serial device such as /dev/ttyAMA0")
    parser.add_argument("--baud", type=int, default=921600, help="serial baud rate (default 921600)")
    parser.add_argument("--system-id", type=int, default=1, help="MAVLink system id, the vehicle's (default 1)")
    parser.add_argument("--component-id", type=int, default=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER,
                        help="MAVLink component id (default 191, MAV_COMP_ID_ONBOARD_COMPUTER)")
    parser.add_argument("--target-system", type=int, default=0, help="GLOBAL_POSITION_SENSOR target system (0: all)")
    parser.add_argument("--target-component", type=int, default=0, help="GLOBAL_POSITION_SENSOR target component")
    parser.add_argument("--gps-id", type=int, default=0, help="GPS_INPUT gps_id (default 0)")
    parser.add_argument("--sensor-id", type=int, default=1, help="GLOBAL_POSITION_SENSOR id = PX4 EKF2_AGP0_ID (default 1)")
    parser.add_argument("--altitude", type=float, default=None,
                        help="AMSL altitude in metres to report (aerloc does not estimate it); default: flagged as not provided")
    parser.add_argument("--altitude-accuracy", type=float, default=None, help="1-σ of --altitude, metres")
    parser.add_argument("--max-yaw-std", type=float, default=15.0,
                        help="send yaw and velocity only while the pose's yaw 1-σ is below this, degrees (default 15)")
    parser.add_argument("--no-velocity", action="store_true", help="never send velocity")
    parser.add_argument("--no-gps-input", action="store_true", help="do not send GPS_INPUT")
    parser.add_argument("--no-global-position", action="store_true", help="do not send GLOBAL_POSITION_SENSOR")
    parser.add_argument("--odometry-wait-ms", type=float, default=20.0,
                        help="how long a pose waits for its frame's odometry (default 20; 0: never, no velocity)")
    parser.add_argument("--lcm-url", default="", help="LCM provider (default: LCM's default, $LCM_DEFAULT_URL)")
    parser.add_argument("--pose-channel", default="AERLOC_POSE")
    parser.add_argument("--odometry-channel", default="AERLOC_ODOMETRY")
    args = parser.parse_args(argv)
    check_endpoint(args.endpoint)
    for name in ("system_id", "component_id"):
        if not 1 <= getattr(args, name) <= 255:
            raise ValueError(f"--{name.replace('_', '-')} must be in 1..255")
    for name in ("target_system", "target_component", "gps_id", "sensor_id"):
        if not 0 <= getattr(args, name) <= 255:
            raise ValueError(f"--{name.replace('_', '-')} must be in 0..255")
    for name in ("altitude", "altitude_accuracy", "max_yaw_std", "odometry_wait_ms"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise ValueError(f"--{name.replace('_', '-')} must be finite")
    if args.altitude_accuracy is not None and (args.altitude_accuracy <= 0 or args.altitude is None):
        raise ValueError("--altitude-accuracy must be > 0 and needs --altitude")
    if args.max_yaw_std <= 0 or args.odometry_wait_ms < 0 or args.baud <= 0:
        raise ValueError("--max-yaw-std and --baud must be > 0, --odometry-wait-ms ≥ 0")
    if args.no_gps_input and args.no_global_position:
        raise ValueError("--no-gps-input and --no-global-position together leave nothing to send")
    return args


def run(args) -> int:
    import lcm

    from .messages import aerloc

    config = MappingConfig(altitude_m=args.altitude, altitude_accuracy_m=args.altitude_accuracy, gps_id=args.gps_id,
                           sensor_id=args.sensor_id, target_system=args.target_system,
                           target_component=args.target_component, max_yaw_std_deg=args.max_yaw_std,
                           velocity=not args.no_velocity)
    connection = mavutil.mavlink_connection(args.endpoint, baud=args.baud, source_system=args.system_id,
                                            source_component=args.component_id, dialect="common", autoreconnect=True)
    if sys.modules[type(connection.mav).__module__].WIRE_PROTOCOL_VERSION != "2.0":
        raise RuntimeError("pymavlink did not select MAVLink 2")
    bridge = Bridge(connection, config, gps_input=not args.no_gps_input, global_position=not args.no_global_position,
                    odometry_wait_s=args.odometry_wait_ms / 1000.0)
    lc = lcm.LCM(args.lcm_url) if args.lcm_url else lcm.LCM()
    lc.subscribe(args.pose_channel, lambda _, data: bridge.on_pose(aerloc.pose_t.decode(data), time.monotonic_ns()))
    lc.subscribe(args.odometry_channel, lambda _, data: bridge.on_odometry(aerloc.odometry_t.decode(data)))

    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.append(True))
    print(f"{PROG}: ready: {args.pose_channel} + {args.odometry_channel} → {args.endpoint} "
          f"(MAVLink 2, system {args.system_id}, component {args.component_id})", file=sys.stderr, flush=True)
    next_heartbeat = time.monotonic()
    readable = [lc.fileno()] + ([connection.fd] if getattr(connection, "fd", None) is not None else [])
    while not stop:
        now = time.monotonic()
        if now >= next_heartbeat:
            bridge.heartbeat()
            next_heartbeat = max(next_heartbeat + 1.0, now)
        deadline = bridge.poll(time.monotonic_ns())
        wait = next_heartbeat - time.monotonic()
        if deadline is not None:
            wait = min(wait, deadline)
        try:
            ready, _, _ = select.select(readable, [], [], max(wait, 0.0))
        except InterruptedError:
            continue
        if lc.fileno() in ready:
            lc.handle()
        if len(readable) > 1 and readable[1] in ready:
            # Read what the autopilot sends: udpin learns its peer from it, and a serial port's
            # input buffer must not fill. The bridge acts on none of it.
            for _ in range(100):
                if connection.recv_msg() is None:
                    break
    if bridge.pending is not None:
        bridge.send(*bridge.pending)
    print(bridge.summary(), file=sys.stderr, flush=True)
    return 0


def main(argv=None) -> int:
    try:
        args = parse_args(argv)
        return run(args)
    except (ValueError, OSError, RuntimeError, ImportError) as error:
        print(f"{PROG}: {error}", file=sys.stderr)
        return 2 if isinstance(error, ValueError) else 1
