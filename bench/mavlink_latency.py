"""Latency the MAVLink bridge adds per pose (issue 17 target: p99 ≤ 2 ms). docs/autopilot.md.

    scripts/in_netns.sh .venv/bin/python bench/mavlink_latency.py               # 1000 poses at 20 Hz
    scripts/in_netns.sh .venv/bin/python bench/mavlink_latency.py --poses 3000 --rate 50
    sudo unshare -n sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && \
        .venv/bin/python bench/mavlink_latency.py --realtime'      # bridge under SCHED_FIFO

Starts `python -m train.mavlink_bridge` as its own process, publishes pose_t + odometry_t pairs
back to back (the node's order) over LCM at camera rate, and receives the MAVLink datagrams on a
UDP socket. Prints two figures:
  bridge    LCM pose receipt → sendto of the last message for that pose, timed inside the bridge
            (includes the wait for the frame's odometry); the bridge's own summary line
  external  LCM publish here → GPS_INPUT datagram received here (adds LCM and UDP loopback
            delivery and both processes' scheduling): an upper bound seen from outside
Poses are synthetic (seeded), converged, with valid odometry: every pose takes the longest path
(fix, velocity, yaw, both messages).
"""
from __future__ import annotations

import argparse
import math
import os
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from train.runtime.messages import aerloc  # noqa: E402

URL = "udpm://239.255.76.67:7667?ttl=0"
T0 = 1_700_000_000_000_000


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def messages(rng, step):
    pose = aerloc.pose_t()
    pose.utime = T0 + step * 50_000
    pose.latitude, pose.longitude = 40.70 + rng.uniform(0, 0.01), -74.01 + rng.uniform(0, 0.01)
    pose.yaw = rng.uniform(-math.pi, math.pi)
    pose.x, pose.y = 583_000.0, 4_506_000.0
    pose.covariance = [[400.0, 10.0, 0.0], [10.0, 300.0, 0.0], [0.0, 0.0, 0.003]]
    pose.effective_particles, pose.particles, pose.converged = 3000.0, 5000, True
    odometry = aerloc.odometry_t()
    odometry.utime, odometry.valid = pose.utime, True
    odometry.forward, odometry.left, odometry.dyaw = rng.uniform(5, 15), rng.uniform(-1, 1), rng.uniform(-0.05, 0.05)
    odometry.matches, odometry.inliers = 200, 150
    return pose, odometry


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=1000)
    parser.add_argument("--rate", type=float, default=20.0, help="poses per second (camera rate)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--realtime", action="store_true",
                        help="run the bridge under SCHED_FIFO priority 10 (chrt; needs root outside a user namespace), "
                             "as on a companion computer that shares its cores with other work")
    args = parser.parse_args()
    if args.poses < 10 or args.rate <= 0:
        print("mavlink_latency: --poses ≥ 10 and --rate > 0 required", file=sys.stderr)
        return 2
    import lcm

    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    port = receiver.getsockname()[1]
    prefix = ["chrt", "-f", "10"] if args.realtime else []
    bridge = subprocess.Popen([*prefix, sys.executable, "-m", "train.mavlink_bridge", "--endpoint", f"udpout:127.0.0.1:{port}",
                               "--lcm-url", URL], stderr=subprocess.PIPE, text=True, cwd=ROOT / "python")
    line = bridge.stderr.readline()
    if "ready" not in line:
        print(f"mavlink_latency: bridge did not start: {line.strip()} {bridge.stderr.read().strip()}", file=sys.stderr)
        return 1
    connection = lcm.LCM(URL)
    parser_ = mavlink.MAVLink(None)
    rng = np.random.default_rng(args.seed)
    published: dict[int, int] = {}
    external: list[int] = []
    errors = 0

    def drain(timeout_s):
        nonlocal errors
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([receiver], [], [], left)[0]:
                return
            data = receiver.recv(4096)
            arrival = time.monotonic_ns()
            for message in parser_.parse_buffer(data) or []:
                if message.get_type() == "GPS_INPUT" and message.time_usec in published:
                    external.append(arrival - published.pop(message.time_usec))
            errors = parser_.total_receive_errors

    period = 1.0 / args.rate
    next_time = time.monotonic() + 0.5  # the bridge subscribes before "ready"; let LCM settle
    for step in range(args.poses):
        drain(max(0.0, next_time - time.monotonic()))
        pose, odometry = messages(rng, step)
        published[pose.utime] = time.monotonic_ns()
        connection.publish("AERLOC_POSE", pose.encode())
        connection.publish("AERLOC_ODOMETRY", odometry.encode())
        next_time += period
    drain(0.5)
    bridge.send_signal(signal.SIGINT)
    _, tail = bridge.communicate(timeout=10)
    summary = [line for line in tail.splitlines() if "latency" in line]
    print(f"mavlink_latency: {args.poses} poses at {args.rate:g} Hz{' (bridge SCHED_FIFO)' if args.realtime else ''}, {len(external)} GPS_INPUT received, "
          f"{len(published)} lost, {errors} receive errors")
    print(f"  bridge    {summary[-1].split('; ', 1)[-1] if summary else 'no summary: ' + tail.strip()}")
    if external:
        print(f"  external  LCM publish → GPS_INPUT received p50 {percentile(external, 0.5) / 1e6:.3f} ms, "
              f"p99 {percentile(external, 0.99) / 1e6:.3f} ms, max {max(external) / 1e6:.3f} ms")
    return 0 if external and not published and errors == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
