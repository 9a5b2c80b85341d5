"""train.runtime.bridge: the LCM → MAVLink loop without sockets (a capture connection), and its
options (the end-to-end test over UDP is tests/integration/test_mavlink_end_to_end.py)."""
import io

import pytest

from tests.python.train.runtime.test_mavlink import UTIME, odometry, pose
from train.runtime import mavlink as mapping
from train.runtime.bridge import Bridge, main
from train.runtime.mavlink import MappingConfig, mavlink

F = mavlink  # the GPS_INPUT_IGNORE_FLAG_* constants


def decode_all(data: bytes):
    parser = mavlink.MAVLink(None)
    messages = parser.parse_buffer(data) or []
    assert parser.total_receive_errors == 0
    return messages


class Capture:
    """A stand-in for a mavutil connection: ``mav`` writes into a buffer."""

    def __init__(self):
        self.buffer = io.BytesIO()
        self.mav = mavlink.MAVLink(self.buffer, srcSystem=9, srcComponent=191)
        self.mav.WIRE_PROTOCOL_VERSION = "2.0"

    def messages(self):
        return decode_all(self.buffer.getvalue())


def test_fields_encode_and_decode_through_pymavlink():
    capture = Capture()
    for p in (pose(), pose(converged=False)):
        capture.mav.send(capture.mav.gps_input_encode(**mapping.gps_input_fields(p, odometry(), 1.0)))
        capture.mav.send(capture.mav.global_position_sensor_encode(**mapping.global_position_sensor_fields(p)))
    gps_fix, sensor_fix, gps_lost, sensor_lost = capture.messages()
    assert [m.get_type() for m in (gps_fix, sensor_fix)] == ["GPS_INPUT", "GLOBAL_POSITION_SENSOR"]
    assert all(m.get_msgbuf()[0] == 0xFD and m.get_srcSystem() == 9 for m in (gps_fix, gps_lost))
    assert (gps_fix.lat, gps_fix.lon, gps_fix.fix_type, gps_fix.yaw) == (407040475, -740151127, 3, 36000)
    assert gps_fix.vn == pytest.approx(10.0) and gps_lost.fix_type == 1
    assert sensor_fix.lat == 407040475 and sensor_lost.lat == mapping.INT32_MAX


def test_bridge_pairs_each_pose_with_its_frames_odometry():
    capture = Capture()
    bridge = Bridge(capture, MappingConfig(), odometry_wait_s=0.02)
    first, second = pose(utime=UTIME), pose(utime=UTIME + 1_000_000)
    bridge.on_pose(first, receipt_ns=0)
    bridge.on_odometry(odometry(utime=UTIME))                 # the node's order: pose, then odometry
    bridge.on_pose(second, receipt_ns=1_000_000_000)
    assert bridge.poll(1_010_000_000) == pytest.approx(0.01)  # still waiting for its odometry
    assert bridge.poll(1_030_000_000) is None                 # overdue: sent without velocity
    bridge.on_odometry(odometry(utime=UTIME + 1_000_000))     # too late; changes nothing sent
    gps = [m for m in capture.messages() if m.get_type() == "GPS_INPUT"]
    assert [m.time_usec for m in gps] == [UTIME, UTIME + 1_000_000]
    assert gps[0].ignore_flags & F.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ  # first frame: no interval yet
    assert gps[1].ignore_flags & F.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ
    assert bridge.sent == bridge.fixes == 2 and len(bridge.latencies_ns) == 2

    bridge.on_pose(pose(utime=UTIME + 2_000_000), receipt_ns=2_000_000_000)
    bridge.on_odometry(odometry(forward=7.0, utime=UTIME + 2_000_000))
    last = [m for m in capture.messages() if m.get_type() == "GPS_INPUT"][-1]
    assert not last.ignore_flags & F.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ and last.vn == pytest.approx(7.0)


def test_a_newer_pose_sends_the_waiting_one_first():
    capture = Capture()
    bridge = Bridge(capture, MappingConfig(), gps_input=True, global_position=False)
    bridge.on_pose(pose(utime=UTIME), 0)
    bridge.on_pose(pose(utime=UTIME + 500_000), 1)
    assert [m.time_usec for m in capture.messages()] == [UTIME]
    assert bridge.pending[0].utime == UTIME + 500_000


@pytest.mark.parametrize("arguments, words", [
    ([], "--endpoint"),
    (["--endpoint", "udpout:localhost"], "HOST:PORT"),
    (["--endpoint", "udpin:0.0.0.0:0"], "1..65535"),
    (["--endpoint", "tcp:1.2.3.4:5"], "serial device path"),
    (["--endpoint", "/no/such/tty"], "no such serial device"),
    (["--endpoint", "udpout:127.0.0.1:14550", "--system-id", "0"], "--system-id"),
    (["--endpoint", "udpout:127.0.0.1:14550", "--component-id", "256"], "--component-id"),
    (["--endpoint", "udpout:127.0.0.1:14550", "--altitude", "inf"], "--altitude"),
    (["--endpoint", "udpout:127.0.0.1:14550", "--altitude-accuracy", "2"], "needs --altitude"),
    (["--endpoint", "udpout:127.0.0.1:14550", "--no-gps-input", "--no-global-position"], "nothing to send"),
    (["--endpoint", "udpout:127.0.0.1:14550", "--baud", "fast"], "--baud"),
])
def test_bad_options_are_one_line_errors(capsys, arguments, words):
    assert main(arguments) == 2
    error = capsys.readouterr().err
    assert words in error and len(error.strip().splitlines()) == 1 and error.startswith("aerloc_mavlink: ")
