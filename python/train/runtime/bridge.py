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
import select
import signal
import sys
import time
from pathlib import Path

import lcm

# mavutil and the dialect come from .mavlink, which sets MAVLINK20 before pymavlink is imported.
from .mavlink import (MappingConfig, global_position_sensor_fields, gps_input_fields, mavlink, mavutil,
                      no_fix_reason)

PROG = "aerloc_mavlink"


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
    # Imported here: the generated LCM code exists only after a build, and main reports its
    # absence in one line.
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
