"""train.view.flight: the view's state from messages and its event stream (no sockets)."""
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from train.view import flight
from train.view.flight import FlightView, Track, TruthFile, ellipse

from .fakes import ORIGIN, odometry, particles, pose, truth_csv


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
    monkeypatch.setattr(flight, "TRACK_MAX_POINTS", 10)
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
    monkeypatch.setattr(flight, "CLIENT_QUEUE", 3)
    view = FlightView(ORIGIN, TruthFile(None, {}))
    slow, fast = view.subscribe(), view.subscribe()
    for utime in range(3):
        view.on_particles(particles(utime, [583000.0], [4506000.0]))
        fast.get_nowait()
    assert slow.get_nowait() is None and slow.empty()  # the stream ends; the page reconnects
    assert view.clients == [fast]

