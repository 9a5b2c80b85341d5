"""train.evaluation.flights.worker: the embedding diagnostic cuts frames as the node does."""
from types import SimpleNamespace

import numpy as np

from train.evaluation.flights import worker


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
