"""End to end (issue 17): a recorded flight → aerloc_node → LCM → aerloc_mavlink → UDP → an
independent MAVLink receiver (pymavlink's mavutil in its own process, strict CRC).

The node runs offline on the recorded camera log (the same code path as live, and deterministic
on a shared machine: a live node drops frames when the CPU is busy); its output log is then
replayed over LCM at camera rate into the bridge, as the node would publish it in flight."""
import json
import math
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import lcm
import pytest

from tests.integration.conftest import BUILD, REPO_ROOT
from train.runtime.messages import aerloc
from train.runtime.node import start_node

GRID = REPO_ROOT / "demo" / "grid.bin"
MODEL = REPO_ROOT / "models" / "image.onnx"
# Seed 2 of the demo area: the stream has unconverged poses first, then converged ones.
SEED, STEPS, RATE_HZ = 0, 160, 20.0  # a flight the node flags converged on part of (with --confidence-hold 20)
SYSTEM_ID, COMPONENT_ID, SENSOR_ID = 42, 191, 7

RECEIVER = textwrap.dedent("""
    import json, os, signal, sys
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil
    out = open(sys.argv[2], "w")
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    # robust_parsing: a frame that fails its CRC becomes BAD_DATA (recorded and failed on)
    # instead of being skipped silently.
    connection = mavutil.mavlink_connection(sys.argv[1], robust_parsing=True)
    print("receiver ready", file=sys.stderr, flush=True)
    while not stop:
        message = connection.recv_match(blocking=True, timeout=0.1)
        if message is None:
            continue
        record = {"msg": message.get_type(), "system": message.get_srcSystem(),
                  "component": message.get_srcComponent(), "magic": message.get_msgbuf()[0],
                  "crc_ok": message.get_type() != "BAD_DATA"}
        if message.get_type() != "BAD_DATA":
            record.update(message.to_dict())
        out.write(json.dumps(record) + "\\n")
        out.flush()
    out.write(json.dumps({"msg": "END", "errors": connection.mav.total_receive_errors,
                          "received": connection.mav.total_packets_received}) + "\\n")
    out.close()
""")


@pytest.fixture(scope="module")
def node_output(tmp_path_factory):
    """The node's output log for the recorded flight: [(channel, bytes)] in publication order."""
    directory = tmp_path_factory.mktemp("mavlink_flight")
    recorded = subprocess.run([sys.executable, "-m", "train.simulate", "--area", str(REPO_ROOT / "demo"),
                               "--steps", str(STEPS), "--seed", str(SEED), "--truth", str(directory / "truth.csv"),
                               "--log-out", str(directory / "flight.lcmlog")],
                              cwd=REPO_ROOT / "python", capture_output=True, text=True, timeout=120)
    assert recorded.returncode == 0, recorded.stderr
    node = BUILD / "aerloc_node"
    if not node.is_file():
        pytest.fail(f"{node} missing: build first (make build)")
    # A short hold of the converged flag (the default 100 steps is most of this 160-step flight):
    # the bridge's handling of both kinds of pose is under test here, not the node's flag rule.
    result = subprocess.run([str(node), "--grid", str(GRID), "--model", str(MODEL), "--seed", "1",
                             "--confidence-hold", "20", "--log-in", str(directory / "flight.lcmlog"), "--log-out", str(directory / "out.lcmlog")],
                            capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr
    return [(event.channel, event.data) for event in lcm.EventLog(str(directory / "out.lcmlog"), "r")]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_for_line(process, words, timeout_s=30.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if words in line:
            return
        if not line and process.poll() is not None:
            break
    process.kill()
    pytest.fail(f"{words!r} never came: {process.stderr.read()}")


def test_every_pose_reaches_an_independent_mavlink_receiver(node_output, lcm_network, tmp_path):
    poses = [aerloc.pose_t.decode(data) for channel, data in node_output if channel == "AERLOC_POSE"]
    odometry = {m.utime: m for m in (aerloc.odometry_t.decode(d) for c, d in node_output if c == "AERLOC_ODOMETRY")}
    converged = [pose for pose in poses if pose.converged]
    assert len(poses) == STEPS and 0 < len(converged) < STEPS, "the flight must have both kinds of pose"

    port = free_udp_port()
    received = tmp_path / "received.jsonl"
    receiver = subprocess.Popen([sys.executable, "-c", RECEIVER, f"udpin:127.0.0.1:{port}", str(received)],
                                stderr=subprocess.PIPE, text=True)
    wait_for_line(receiver, "receiver ready")
    bridge, bridge_log = start_node([sys.executable, "-m", "train.mavlink_bridge", "--endpoint", f"udpout:127.0.0.1:{port}",
                                     "--lcm-url", lcm_network, "--system-id", str(SYSTEM_ID),
                                     "--component-id", str(COMPONENT_ID), "--sensor-id", str(SENSOR_ID)], timeout_s=30)
    started = time.monotonic()
    try:
        connection = lcm.LCM(lcm_network)
        next_time = time.monotonic()
        for channel, data in node_output:  # pose, odometry, status of a frame back to back, as the node does
            connection.publish(channel, data)
            if channel == "AERLOC_STATUS":
                next_time += 1.0 / RATE_HZ
                time.sleep(max(0.0, next_time - time.monotonic()))
        time.sleep(0.5)  # the last datagrams are in flight
    finally:
        bridge.send_signal(signal.SIGINT)
        bridge.wait(10)
        duration_s = time.monotonic() - started
        receiver.send_signal(signal.SIGTERM)
        receiver.wait(10)
    assert bridge.returncode == 0, "".join(bridge_log)
    assert any(f"poses sent {STEPS}, with a fix {len(converged)}" in line for line in bridge_log), "".join(bridge_log)

    records = [json.loads(line) for line in received.read_text().splitlines()]
    end = records.pop()
    assert end["msg"] == "END" and end["errors"] == 0
    assert all(r["crc_ok"] for r in records), "a frame failed its CRC"
    assert all(r["magic"] == 0xFD for r in records), "every frame MAVLink 2"
    assert all((r["system"], r["component"]) == (SYSTEM_ID, COMPONENT_ID) for r in records)
    by_type = {}
    for record in records:
        by_type.setdefault(record["msg"], []).append(record)
    assert set(by_type) == {"HEARTBEAT", "GPS_INPUT", "GLOBAL_POSITION_SENSOR"}
    heartbeats = by_type["HEARTBEAT"]
    assert len(heartbeats) >= int(duration_s) - 1 and all(h["type"] == 18 for h in heartbeats)  # ONBOARD_CONTROLLER

    gps = {r["time_usec"]: r for r in by_type["GPS_INPUT"]}
    sensor = {r["time_usec"] - r["processing_time"]: r for r in by_type["GLOBAL_POSITION_SENSOR"]}
    assert len(gps) == len(by_type["GPS_INPUT"]) == STEPS, "one GPS_INPUT per pose, with the frame's timestamp"
    assert len(sensor) == len(by_type["GLOBAL_POSITION_SENSOR"]) == STEPS
    with_velocity = 0
    for pose in poses:
        g, s = gps[pose.utime], sensor[pose.utime]
        if pose.converged:
            assert g["fix_type"] == 3 and s["flags"] == 0 and s["id"] == SENSOR_ID
            for message in (g, s):
                assert abs(message["lat"] * 1e-7 - pose.latitude) <= 1e-7
                assert abs(message["lon"] * 1e-7 - pose.longitude) <= 1e-7
            accuracy = math.sqrt(pose.covariance[0][0] + pose.covariance[1][1])
            assert g["horiz_accuracy"] == pytest.approx(accuracy, rel=1e-6) and s["eph"] == pytest.approx(accuracy, rel=1e-6)
            assert g["ignore_flags"] & 1 and math.isnan(s["alt"])  # no altitude configured: none claimed
            heading = (90.0 - math.degrees(pose.yaw)) % 360.0
            if g["yaw"]:
                assert abs((g["yaw"] / 100.0 - heading + 180.0) % 360.0 - 180.0) <= 0.01
            if not g["ignore_flags"] & 8:
                with_velocity += 1
                o = odometry[pose.utime]
                speed = math.hypot(o.forward, o.left) / 1.0  # the simulator's frames are 1 s apart
                assert math.hypot(g["vn"], g["ve"]) == pytest.approx(speed, rel=1e-4)
        else:
            assert g["fix_type"] < 2 and (g["lat"], g["lon"]) == (0, 0) and g["yaw"] == 0, "no fix while unconverged"
            assert s["flags"] & 1 and s["lat"] == s["lon"] == 2**31 - 1 and math.isnan(s["eph"])
        finite = [v for k, v in g.items() if isinstance(v, float)]
        assert all(math.isfinite(v) for v in finite), g  # GPS_INPUT: nothing non-finite, ever
    assert with_velocity > 0, "converged frames with valid odometry carry a velocity"
