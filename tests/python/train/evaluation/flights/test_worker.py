"""train.evaluation.flights.worker: the embedding diagnostic cuts frames as the node does; a
pinhole camera's flight (what the node receives)."""
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from train.evaluation.flights import worker
from train.evaluation.flights.config import camera_config
from train.sim.area import load_area
from train.sim.simulate import simulate_flight

DEMO = Path(__file__).resolve().parents[5] / "demo"


def test_the_embedding_diagnostic_crops_the_frame_as_the_node_does(monkeypatch):
    """cpp/src/embedder.cpp: the centre square of side footprint / metres-per-pixel, then resized."""
    seen = []

    class Session:
        def get_inputs(self):
            return [SimpleNamespace(name="image")]

        def run(self, _, feeds):
            seen.append(feeds["image"])
            return [np.zeros((len(feeds["image"]), 4), np.float32)]

    monkeypatch.setattr(worker, "_image_session", lambda model: Session())
    frame = np.zeros((128, 128, 3), np.uint8)
    frame[32:96, 32:96] = 200  # the centre 64 px: what a 2× higher aircraft's footprint covers
    grid = SimpleNamespace(input_px=32, footprint_m=115.2, interpolate=lambda x, y, yaw: np.ones(4, np.float32))
    flight = SimpleNamespace(x=np.zeros(2), y=np.zeros(2), yaw=np.zeros(2))
    grid_flat = np.zeros((10, 4), np.float32)
    mpp = np.array([115.2 / 64, 115.2 / 128])  # frame 0: footprint = 64 px; frame 1: the whole frame
    worker.embedding_diagnostic(np.stack([frame, frame]), flight, grid, grid_flat, "model.onnx", 1, mpp)
    images = seen[0]
    assert images.shape == (2, 3, 32, 32)
    assert np.all(images[0] == 200)  # only the centre square
    assert images[1].min() == 0 and images[1].max() == 200  # the whole frame, border included


def test_an_off_grid_step_leaves_each_rank_beside_its_own_step(monkeypatch):
    """Steps whose truth is off the grid are dropped with their rank, not from the end."""
    class Session:
        def get_inputs(self):
            return [SimpleNamespace(name="image")]

        def run(self, _, feeds):  # frame k describes itself as k in every dimension
            return [np.repeat(feeds["image"][:, :1, 0, 0], 4, axis=1).astype(np.float32)]

    monkeypatch.setattr(worker, "_image_session", lambda model: Session())
    frames = np.zeros((5, 8, 8, 3), np.uint8)
    for k in range(5):
        frames[k] = k
    flight = SimpleNamespace(x=np.arange(5.0), y=np.zeros(5), yaw=np.zeros(5))
    # The truth's descriptor equals the frame's own (distance 0) except off the grid at x = 2.
    grid = SimpleNamespace(input_px=8, footprint_m=8.0,
                           interpolate=lambda x, y, yaw: None if x == 2 else np.full(4, x, np.float32))
    grid_flat = np.zeros((3, 4), np.float32)
    out = worker.embedding_diagnostic(frames, flight, grid, grid_flat, "model.onnx", 1, np.ones(5))
    assert out["embedding_steps"] == [0, 1, 3, 4]
    assert len(out["embedding_rank"]) == 4
    np.testing.assert_allclose(out["embedding_true_distance"], 0.0, atol=1e-5)


def test_a_pinhole_flight_gives_the_node_attitude_or_a_stated_scale():
    area = load_area(DEMO)
    flight = simulate_flight(area, 4, np.random.default_rng(0))
    section = {"model": "pinhole", "width": 160, "height": 120, "fov_deg": 90, "altitude_m": 200, "tilt_walk_deg": 10}
    with_attitude = worker.PinholeFlight(area, flight, camera_config(section, "test"), 7, 115.2)
    frames = list(with_attitude.frames())
    assert frames[0].shape == (120, 160, 3) and frames[0].std() > 10
    assert len(with_attitude.views) == 4 and with_attitude.views[0].shape == (128, 128, 3)
    assert np.all(with_attitude.stated_mpp == 0)  # the node derives the scale from the height
    roll, pitch, height = with_attitude.attitudes[3]
    assert (roll, pitch) == (with_attitude.roll[3], with_attitude.pitch[3]) and roll != 0
    assert height == 200 * flight.scale[3]
    without = worker.PinholeFlight(area, flight, camera_config({**section, "attitude_input": False}, "test"), 7, 115.2)
    assert without.attitudes is None
    np.testing.assert_allclose(without.stated_mpp, 200 * flight.scale / 80.0)  # f = 80 px at 90° over 160 px
    np.testing.assert_array_equal(without.roll, with_attitude.roll)  # the same walk: only the input differs


def test_a_prior_disc_holds_the_start_uniformly_and_says_where_in_latitude_and_longitude():
    from rasterio.warp import transform

    area = SimpleNamespace(crs="EPSG:32618")
    flight = SimpleNamespace(x=np.array([600500.0]), y=np.array([4528000.0]))
    offsets = []
    for seed in range(400):
        text, recorded = worker.prior_argument(area, flight, {"radius_m": 1000.0}, seed)
        lat, lon, radius = map(float, text.split(","))
        assert radius == 1000.0 and recorded["radius_m"] == 1000.0
        (x,), (y,) = transform("EPSG:4326", "EPSG:32618", [lon], [lat])
        offset = np.hypot(x - flight.x[0], y - flight.y[0])
        assert offset <= 1000.0 and abs(offset - recorded["offset_m"]) < 0.1
        offsets.append(offset)
    assert worker.prior_argument(area, flight, {"radius_m": 1000.0}, 7) == \
        worker.prior_argument(area, flight, {"radius_m": 1000.0}, 7)
    # Uniform over the disc: the offset's distribution is r², its mean 2R/3 and median R/√2.
    assert abs(np.mean(offsets) - 667) < 35 and abs(np.median(offsets) - 707) < 60
    # With a heading: the true one (the map frame's yaw, as the node takes it) off by N(0, σ).
    flight.yaw = np.array([0.5])
    errors = []
    for seed in range(400):
        text, recorded = worker.prior_argument(area, flight, {"radius_m": 1000.0, "yaw_sigma_deg": 10.0}, seed)
        fields = list(map(float, text.split(",")))
        assert len(fields) == 5 and fields[4] == 10.0
        errors.append(fields[3] - np.degrees(0.5))
        assert abs(errors[-1] - recorded["yaw_error_deg"]) < 0.01
    assert abs(np.mean(errors)) < 1.5 and abs(np.std(errors) - 10) < 1.0


def test_a_heading_track_is_the_true_yaw_off_by_a_flights_bias_and_each_frames_noise():
    steps = 2000
    flight = SimpleNamespace(yaw=np.linspace(-3.0, 3.0, steps))
    track, recorded = worker.heading_track(flight, {"sigma_deg": 10.0}, 5)
    assert track == worker.heading_track(flight, {"sigma_deg": 10.0}, 5)[0]  # seeded
    yaws, sigmas = np.array(track).T
    assert np.all(sigmas == np.radians(10.0)) and np.all(np.abs(yaws) <= np.pi)
    errors = np.degrees(np.angle(np.exp(1j * (yaws - flight.yaw))))
    # Per frame around the flight's bias, with σ/√2 of noise.
    assert abs(np.mean(errors) - recorded["bias_deg"]) < 0.5
    assert abs(np.std(errors) - 10 / np.sqrt(2)) < 0.4
    assert recorded["sigma_deg"] == 10.0
    # The bias over flights: N(0, σ/√2).
    biases = [worker.heading_track(flight, {"sigma_deg": 10.0}, seed)[1]["bias_deg"] for seed in range(300)]
    assert abs(np.mean(biases)) < 1.0 and abs(np.std(biases) - 10 / np.sqrt(2)) < 0.8


def test_no_embedding_diagnostic_of_a_view_the_node_does_not_see():
    section = {"model": "pinhole", "width": 160, "height": 120, "fov_deg": 90, "altitude_m": 200, "tilt_walk_deg": 10}
    with_attitude = {"camera": camera_config(section, "test"), "embedding_every": 5}
    assert worker.diagnostic_every(with_attitude) == 5
    without = {"camera": camera_config({**section, "attitude_input": False}, "test"), "embedding_every": 5}
    assert worker.diagnostic_every(without) == 0
    ideal = {"camera": {"footprint_m": 115.2, "image_px": 128}, "embedding_every": 3}
    assert worker.diagnostic_every(ideal) == 3
