from pathlib import Path

import lcm
import numpy as np
import pytest

from train.runtime.messages import aerloc
from train.sim.area import load_area
from train.sim.simulate import (FlightParameters, Teleport, image_message, main, read_truth, render_camera,
                                simulate_flight, step_utimes, write_image_log, write_truth)

DEMO = load_area(Path(__file__).resolve().parents[4] / "demo")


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


def test_distance_flights_stop_once_the_distance_is_flown():
    flight = simulate_flight(DEMO, 10_000, np.random.default_rng(5), distance_m=700.0)
    flown = np.cumsum(np.hypot(np.diff(flight.x), np.diff(flight.y)))
    assert flown[-1] >= 700.0 - 1e-6 and flown[-2] < 700.0
    assert len(simulate_flight(DEMO, 20, np.random.default_rng(5), distance_m=1e6)) == 20  # steps cap it


def test_kinematics_follow_the_paper_statistics():
    """Initial speed ~ N(5, 1) m/s, acceleration commands ~ N(0, 0.33) m/s² (paper 1, §V.C)."""
    params = FlightParameters()
    first_steps, accelerations = [], []
    for seed in range(300):
        flight = simulate_flight(DEMO, 12, np.random.default_rng(seed))
        speed = np.hypot(np.diff(flight.x), np.diff(flight.y)) / params.step_s
        first_steps.append(speed[0])
        inside = (speed[:-1] > params.speed_min + 1) & (speed[:-1] < params.speed_max - 1)
        accelerations += list(np.diff(speed)[inside[: len(speed) - 1]])
    # The first step already carries one acceleration command: N(5, sqrt(1 + 0.33²)).
    assert np.mean(first_steps) == pytest.approx(5.0, abs=0.15)
    assert np.std(first_steps) == pytest.approx(np.hypot(1.0, 0.33), abs=0.12)
    assert np.mean(accelerations) == pytest.approx(0.0, abs=0.03)
    assert np.std(accelerations) == pytest.approx(0.33, abs=0.03)


def test_image_log_holds_one_frame_per_step(tmp_path):
    frames = np.random.default_rng(0).integers(0, 255, (4, 8, 8, 3), dtype=np.uint8)
    utimes = step_utimes(4)
    write_image_log(tmp_path / "f.lcmlog", frames, utimes, [0.9, 0.8, 0.9, 1.0])
    events = list(lcm.EventLog(str(tmp_path / "f.lcmlog"), "r"))
    assert [e.channel for e in events] == ["AERLOC_IMAGE"] * 4 and [e.timestamp for e in events] == utimes
    decoded = [aerloc.image_t.decode(e.data) for e in events]
    assert [d.metres_per_pixel for d in decoded] == [0.9, 0.8, 0.9, 1.0]
    assert np.frombuffer(decoded[2].data, np.uint8).reshape(8, 8, 3).tolist() == frames[2].tolist()
    assert utimes[1] - utimes[0] == 1_000_000  # 1 s steps
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.lcmlog"]  # written under a temporary name


def test_image_log_carries_each_frames_attitude_just_before_it(tmp_path):
    frames = np.zeros((2, 8, 8, 3), np.uint8)
    utimes = step_utimes(2)
    write_image_log(tmp_path / "f.lcmlog", iter(frames), utimes, [0.0, 0.0], attitudes=[(0.1, -0.2, 250.0), (0.0, 0.05, 260.0)])
    events = list(lcm.EventLog(str(tmp_path / "f.lcmlog"), "r"))
    assert [e.channel for e in events] == ["AERLOC_ATTITUDE", "AERLOC_IMAGE"] * 2
    attitude = aerloc.attitude_t.decode(events[2].data)
    assert (attitude.utime, attitude.roll, attitude.pitch, attitude.altitude_agl) == (utimes[1], 0.0, 0.05, 260.0)
    assert aerloc.image_t.decode(events[3].data).utime == utimes[1] == events[2].timestamp


def test_image_log_carries_each_frames_heading_just_before_it(tmp_path):
    frames = np.zeros((2, 8, 8, 3), np.uint8)
    utimes = step_utimes(2)
    write_image_log(tmp_path / "f.lcmlog", frames, utimes, [0.9, 0.9], headings=[(1.0, 0.1), (-2.0, 0.2)])
    events = list(lcm.EventLog(str(tmp_path / "f.lcmlog"), "r"))
    assert [e.channel for e in events] == ["AERLOC_HEADING", "AERLOC_IMAGE"] * 2
    heading = aerloc.heading_t.decode(events[2].data)
    assert (heading.utime, heading.yaw, heading.yaw_sigma) == (utimes[1], -2.0, 0.2) and events[2].timestamp == utimes[1]


def test_cli_writes_an_offline_log_and_rejects_bad_input(tmp_path, capsys):
    demo = Path(__file__).resolve().parents[4] / "demo"
    assert main(["--area", str(demo), "--distance", "60", "--seed", "1", "--truth", str(tmp_path / "t.csv"),
                 "--log-out", str(tmp_path / "f.lcmlog"), "--image-px", "32", "--variant", "blur"]) == 0
    truth = read_truth(tmp_path / "t.csv")
    assert len(list(lcm.EventLog(str(tmp_path / "f.lcmlog"), "r"))) == len(truth["x"]) >= 7
    assert main(["--area", str(demo), "--distance", "-5", "--truth", str(tmp_path / "u.csv")]) == 1
    assert main(["--area", str(demo), "--variant", "fog", "--truth", str(tmp_path / "u.csv"),
                 "--log-out", str(tmp_path / "u.lcmlog")]) == 1
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 2 and "--distance" in error[0] and "fog" in error[1]
    assert not (tmp_path / "u.csv").exists() and not (tmp_path / "u.lcmlog").exists()


def test_a_teleport_jumps_half_way_and_leaves_the_first_half_as_it_was():
    params = FlightParameters()
    plain = simulate_flight(DEMO, 10_000, np.random.default_rng(4), distance_m=900.0)
    teleport = Teleport(distance_min_m=300.0, distance_max_m=400.0)
    jumped = simulate_flight(DEMO, 10_000, np.random.default_rng(4), distance_m=900.0, teleport=teleport,
                             teleport_rng=np.random.default_rng([4, 1]))
    k = jumped.teleport_step
    assert plain.teleport_step is None and k is not None
    # Before the jump: the very flight the seed flies without one (same draws of the main rng).
    np.testing.assert_array_equal(jumped.x[:k], plain.x[:k])
    np.testing.assert_array_equal(jumped.yaw[:k + 1], plain.yaw[:k + 1])
    flown = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(plain.x), np.diff(plain.y)))])
    assert flown[k - 1] < 450.0 <= flown[k]  # half of the 900 m
    jump = np.hypot(jumped.x[k] - plain.x[k], jumped.y[k] - plain.y[k])
    assert 300.0 <= jump <= 400.0 and jump == pytest.approx(jumped.teleport_m)
    # Inside the margin after the jump, and ordinary steps on both sides of it.
    east, south = jumped.x[k] - DEMO.transform.x0, DEMO.transform.y0 - jumped.y[k]
    width_m, height_m = DEMO.size_m
    assert params.margin_m < east < width_m - params.margin_m and params.margin_m < south < height_m - params.margin_m
    steps = np.hypot(np.diff(jumped.x), np.diff(jumped.y))
    assert np.delete(steps, k - 1).max() <= params.speed_max + 1e-9
    again = simulate_flight(DEMO, 10_000, np.random.default_rng(4), distance_m=900.0, teleport=teleport,
                            teleport_rng=np.random.default_rng([4, 1]))
    np.testing.assert_array_equal(again.x, jumped.x)  # seeded


def test_a_teleport_that_cannot_fit_is_refused():
    with pytest.raises(ValueError, match="stays inside"):
        simulate_flight(DEMO, 100, np.random.default_rng(0), teleport=Teleport(distance_min_m=50_000, distance_max_m=60_000),
                        teleport_rng=np.random.default_rng(1))
    with pytest.raises(ValueError, match="teleport_rng"):
        simulate_flight(DEMO, 100, np.random.default_rng(0), teleport=Teleport())
