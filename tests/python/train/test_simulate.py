from pathlib import Path

import numpy as np
import pytest

from train.area import load_area
from train.messages import aerloc
from train.simulate import (FlightParameters, image_message, read_truth, render_camera, simulate_flight,
                            write_truth)

DEMO = load_area(Path(__file__).resolve().parents[3] / "demo")


def test_flight_is_reproducible_and_stays_inside_the_margin():
    params = FlightParameters()
    first = simulate_flight(DEMO, 400, np.random.default_rng(3))
    again = simulate_flight(DEMO, 400, np.random.default_rng(3))
    np.testing.assert_array_equal(first.x, again.x)
    width_m, height_m = DEMO.size_m
    east = first.x - DEMO.transform.x0
    south = DEMO.transform.y0 - first.y
    # The look-ahead steers back before the margin; one step of overshoot at most.
    slack = params.speed_max * params.step_s
    assert east.min() > params.margin_m - slack and east.max() < width_m - params.margin_m + slack
    assert south.min() > params.margin_m - slack and south.max() < height_m - params.margin_m + slack


def test_kinematics_respect_the_bounds():
    params = FlightParameters()
    flight = simulate_flight(DEMO, 300, np.random.default_rng(1))
    step = np.hypot(np.diff(flight.x), np.diff(flight.y))
    assert step.min() >= params.speed_min - 1e-9 and step.max() <= params.speed_max + 1e-9
    assert flight.scale.min() >= params.scale_min and flight.scale.max() <= params.scale_max
    assert np.all(np.abs(flight.yaw) <= np.pi)


def test_camera_frames_are_distinct_real_images():
    flight = simulate_flight(DEMO, 3, np.random.default_rng(0))
    frames = render_camera(DEMO, flight, 115.2, 96)
    assert frames.shape == (3, 96, 96, 3) and frames.dtype == np.uint8
    assert frames[0].std() > 10  # real texture, not padding
    assert np.abs(frames[0].astype(int) - frames[2].astype(int)).mean() > 1


def test_truth_round_trip(tmp_path):
    flight = simulate_flight(DEMO, 5, np.random.default_rng(0))
    write_truth(tmp_path / "t.csv", [10, 20, 30, 40, 50], flight, np.full(5, 0.9))
    truth = read_truth(tmp_path / "t.csv")
    assert truth["x"] == pytest.approx(flight.x, abs=1e-5) and list(truth["utime"]) == [10, 20, 30, 40, 50]


def test_image_message_encodes_the_frame():
    frame = np.random.default_rng(0).integers(0, 255, (4, 6, 3), dtype=np.uint8)
    decoded = aerloc.image_t.decode(image_message(frame, 7, 0.8).encode())
    assert (decoded.width, decoded.height, decoded.size, decoded.encoding) == (6, 4, 72, aerloc.image_t.ENCODING_RGB8)
    assert np.frombuffer(decoded.data, np.uint8).reshape(4, 6, 3).tolist() == frame.tolist()
