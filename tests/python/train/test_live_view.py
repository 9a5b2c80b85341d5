"""train.live_view: the view's state from messages, its event stream and its HTTP server (no LCM
network: messages are plain objects, logs are files). The browser end: tests/integration/test_live_view_screenshot.py."""
import json
import math
import struct
import threading
import urllib.error
import urllib.request
from io import BytesIO
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from train import live_view
from train.geometry import GeoTransform
from train.live_view import FlightView, Track, TruthFile, ellipse, log_events

ORIGIN = (583000.0, 4507000.0)


def pose(utime, x, y, yaw=0.0, covariance=None, converged=False):
    covariance = covariance if covariance is not None else [[4.0, 0, 0], [0, 1.0, 0], [0, 0, 0.01]]
    return SimpleNamespace(utime=utime, x=x, y=y, yaw=yaw, covariance=covariance, converged=converged,
                           cluster_weight=0.9, effective_particles=1000.0, particles=2000)


def odometry(utime, forward, left=0.0, dyaw=0.0, valid=True):
    return SimpleNamespace(utime=utime, valid=valid, forward=forward, left=left, dyaw=dyaw)


def particles(utime, x, y):
    return SimpleNamespace(utime=utime, total=5000, count=len(x), x=list(x), y=list(y), yaw=[0.0] * len(x))


def truth_csv(path, rows):
    path.write_text("utime,x,y,yaw,scale,metres_per_pixel\n"
                    + "".join(f"{u},{x},{y},{a},1.0,0.9\n" for u, x, y, a in rows))
    return path


def test_ellipse_axes_and_orientation():
    major, minor, angle = ellipse([[9.0, 0, 0], [0, 4.0, 0], [0, 0, 1]])
    assert (major, minor) == pytest.approx((6.0, 4.0)) and math.sin(angle) == pytest.approx(0, abs=1e-12)
    # Turned by 30°: R diag(9, 4) Rᵀ.
    turn = np.array([[math.cos(math.pi / 6), -math.sin(math.pi / 6)], [math.sin(math.pi / 6), math.cos(math.pi / 6)]])
    major, minor, angle = ellipse(turn @ np.diag([9.0, 4.0]) @ turn.T)
    assert (major, minor) == pytest.approx((6.0, 4.0))
    assert math.tan(angle) == pytest.approx(math.tan(math.pi / 6))
    assert ellipse([[math.nan, 0], [0, 1]]) is None
    assert ellipse([[-4.0, 0], [0, 1]]) is None  # not a covariance


def test_track_keeps_points_a_metre_apart_and_flag_changes():
    track = Track()
    assert track.add(0.0, 0.0, 0) == [0.0, 0.0, 0]
    assert track.add(0.5, 0.0, 0) is None
    assert track.add(0.5, 0.0, 1) == [0.5, 0.0, 1]  # converged now: kept however close
    assert track.add(2.0, 0.0, 1) is not None
    assert len(track.points) == 3


def test_track_halves_beyond_its_cap(monkeypatch):
    monkeypatch.setattr(live_view, "TRACK_MAX_POINTS", 10)
    track = Track()
    for i in range(11):
        track.add(10.0 * i, 0.0)
    assert len(track.points) == 6 and track.points[0] == [0.0, 0.0] and track.points[-1] == [100.0, 0.0]


def test_pose_with_truth_gives_error_and_an_odometry_track_from_the_true_start(tmp_path):
    truth = TruthFile(truth_csv(tmp_path / "truth.csv", [(1, 583100, 4506900, 0.0), (2, 583110, 4506900, 0.0),
                                                         (3, 583120, 4506900, 0.0)]), {})
    view = FlightView(ORIGIN, truth)
    events = view.subscribe()
    assert events.get_nowait()[0] == "history"
    view.on_pose(pose(1, 583103.0, 4506904.0))
    kind, data = events.get_nowait()
    assert kind == "pose" and data["e"] == 103.0 and data["n"] == -96.0
    assert data["error_m"] == 5.0 and data["truth"] == {"e": 100.0, "n": -100.0, "yaw": 0.0, "track": True}
    assert data["ellipse"] == [4.0, 2.0, 0.0] and data["track"] == [103.0, -96.0, 0]
    assert events.get_nowait() == ("odometry", {"utime": 1, "e": 100.0, "n": -100.0})
    # Odometry in the previous body frame: facing east, 10 m forward and 2 m left is north-east.
    view.on_odometry(odometry(2, 10.0, left=2.0, dyaw=math.pi / 2))
    assert events.get_nowait() == ("odometry", {"utime": 2, "e": 110.0, "n": -98.0})
    view.on_odometry(odometry(3, 5.0))  # now facing north
    assert events.get_nowait() == ("odometry", {"utime": 3, "e": 110.0, "n": -93.0})
    view.on_odometry(odometry(3, 5.0))  # the same image again: not integrated twice
    assert events.empty()
    assert view.history()["tracks"]["odometry"] == [[100.0, -100.0], [110.0, -98.0], [110.0, -93.0]]


def test_without_truth_the_odometry_track_starts_at_the_first_converged_pose():
    view = FlightView(ORIGIN, TruthFile(None, {}))
    view.on_odometry(odometry(1, 10.0))
    view.on_pose(pose(1, 583000.0, 4506000.0))
    assert view.history()["tracks"]["odometry"] == []
    view.on_pose(pose(2, 583050.0, 4506000.0, yaw=math.pi / 2, converged=True))
    view.on_odometry(odometry(2, 10.0))  # the motion into image 2: before the anchor
    view.on_odometry(odometry(3, 10.0, valid=False))  # failed: no motion
    view.on_odometry(odometry(4, 10.0))
    assert view.history()["tracks"]["odometry"] == [[50.0, -1000.0], [50.0, -990.0]]
    assert view.history()["pose"]["truth"] is None and view.history()["pose"]["error_m"] is None


def test_truth_is_read_when_the_file_appears(tmp_path):
    truth = TruthFile(tmp_path / "truth.csv", {})
    view = FlightView(ORIGIN, truth)
    view.on_pose(pose(1, 583000.0, 4506000.0))
    assert view.pose["truth"] is None
    truth_csv(tmp_path / "truth.csv", [(2, 583000, 4506010, 0.5)])
    view.on_pose(pose(2, 583000.0, 4506000.0))
    assert view.pose["error_m"] == 10.0


def test_non_finite_messages_never_reach_the_page():
    view = FlightView(ORIGIN, TruthFile(None, {}))
    view.on_pose(pose(1, math.nan, 4506000.0))
    assert view.pose is None
    view.on_pose(pose(2, 583000.0, 4506000.0, covariance=[[math.inf, 0, 0], [0, 1, 0], [0, 0, 1]]))
    assert view.pose["ellipse"] is None
    view.on_particles(particles(2, [583001.0, math.nan, 583003.0], [4506001.0, 4506002.0, math.inf]))
    assert view.particles["e"] == [1.0] and view.particles["n"] == [-999.0]
    view.on_particles(SimpleNamespace(utime=3, total=10, count=5, x=[1.0], y=[1.0], yaw=[0.0]))  # count lies
    assert view.particles["utime"] == 2
    assert view.history()["messages"] == 4  # refused ones count too: a lockstep replay waits on it
    json.dumps(view.history(), allow_nan=False)


def test_a_browser_that_falls_behind_is_cut_off_and_others_are_not(monkeypatch):
    monkeypatch.setattr(live_view, "CLIENT_QUEUE", 3)
    view = FlightView(ORIGIN, TruthFile(None, {}))
    slow, fast = view.subscribe(), view.subscribe()
    for utime in range(3):
        view.on_particles(particles(utime, [583000.0], [4506000.0]))
        fast.get_nowait()
    assert slow.get_nowait() is None and slow.empty()  # the stream ends; the page reconnects
    assert view.clients == [fast]


def write_log(path, events):
    import lcm

    log = lcm.EventLog(str(path), "w", overwrite=True)
    for timestamp, channel, data in events:
        log.write_event(timestamp, channel, data)
    log.close()


def test_log_events_reads_lcm_logs_and_stops_at_a_truncated_event(tmp_path):
    events = [(1_000_000, "AERLOC_POSE", b"abc"), (2_000_000, "AERLOC_PARTICLES", bytes(range(200)))]
    write_log(tmp_path / "a.lcmlog", events)
    raw = (tmp_path / "a.lcmlog").read_bytes()
    assert list(log_events(BytesIO(raw))) == events
    assert list(log_events(BytesIO(raw[:-5]))) == events[:1]  # a logger still writing the second
    with pytest.raises(ValueError, match="not an LCM log"):
        list(log_events(BytesIO(b"\0" * 64)))
    with pytest.raises(ValueError, match="corrupt"):
        list(log_events(BytesIO(struct.pack(">IqqII", live_view.LOG_SYNC, 0, 0, 1 << 20, 0))))


def test_replay_dispatches_every_event_and_reports_what_does_not_decode(tmp_path, capsys):
    write_log(tmp_path / "a.lcmlog", [(1, "A", b"1"), (2, "B", b"bad"), (3, "C", b"ignored"), (4, "A", b"2")])
    seen = []

    def broken(data):
        raise ValueError("truncated")

    with open(tmp_path / "a.lcmlog", "rb") as stream:
        live_view.replay_log(stream, {"A": seen.append, "B": broken}, 0, threading.Event())
    assert seen == [b"1", b"2"]
    assert "skipped a message on B" in capsys.readouterr().err


@pytest.fixture
def server():
    image = np.zeros((400, 200, 3), np.uint8)
    background = live_view.map_background(image, GeoTransform(*ORIGIN, 2.0), "EPSG:32618", "test", max_px=100)
    view = FlightView(ORIGIN, TruthFile(None, {}))
    stop = threading.Event()
    httpd = live_view.ViewServer(("127.0.0.1", 0), live_view.make_handler(view, background, stop))
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    yield view, f"http://127.0.0.1:{httpd.server_address[1]}/"
    stop.set()
    httpd.shutdown()
    httpd.server_close()


def test_server_serves_page_map_config_state_and_events(server):
    view, url = server
    page = urllib.request.urlopen(url, timeout=10).read().decode()
    assert '<canvas id="canvas">' in page and "view.js" in page and "http" not in page.replace(url, "")
    assert b"EventSource" in urllib.request.urlopen(url + "view.js", timeout=10).read()
    map_image = Image.open(BytesIO(urllib.request.urlopen(url + "map.jpg", timeout=10).read()))
    assert map_image.size == (50, 100)  # 200×400 reduced to at most 100 px
    config = json.load(urllib.request.urlopen(url + "config.json", timeout=10))
    assert config == {"name": "test", "crs": "EPSG:32618", "x0": ORIGIN[0], "y0": ORIGIN[1], "width_m": 400.0,
                      "height_m": 800.0, "ellipse_sigmas": 2.0,
                      "track_max_points": live_view.TRACK_MAX_POINTS}
    view.on_pose(pose(7, 583010.0, 4506990.0))
    assert json.load(urllib.request.urlopen(url + "state.json", timeout=10))["pose"]["utime"] == 7
    stream = urllib.request.urlopen(url + "events", timeout=10)
    assert stream.headers["Content-Type"] == "text/event-stream"
    assert stream.readline() == b"event: history\n"
    assert json.loads(stream.readline().removeprefix(b"data: "))["pose"]["e"] == 10.0
    assert stream.readline() == b"\n"
    view.on_particles(particles(7, [583001.0], [4506999.0]))
    assert stream.readline() == b"event: particles\n"
    assert json.loads(stream.readline().removeprefix(b"data: "))["e"] == [1.0]
    stream.close()
    with pytest.raises(urllib.error.HTTPError) as error:
        urllib.request.urlopen(url + "nothing", timeout=10)
    assert error.value.code == 404


@pytest.mark.parametrize("arguments, message", [
    (["--area", "demo", "--port", "70000"], "is not a TCP port"),
    (["--area", "demo", "--speed", "-1"], "--speed must be"),
    (["--area", "demo", "--log-in", "missing.lcmlog"], "no such file"),
    (["--area", "no/such/area"], "no/such/area"),
])
def test_bad_arguments_are_one_line_errors(arguments, message, capsys):
    assert live_view.main(arguments) == 1
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
