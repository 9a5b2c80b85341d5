"""train.detection.data: the seeded, resumable batch sampler."""
import torch

from train.detection.data import BuildingStore, DetectionBatchSampler



def test_sampler_batches_are_seeded_and_resumable(skeleton_config):
    store = BuildingStore(skeleton_config, "train")
    first = DetectionBatchSampler(store, skeleton_config, seed=3)
    first.sample()
    state = first.state_dict()
    expected = first.sample()
    second = DetectionBatchSampler(store, skeleton_config, seed=99)
    second.load_state_dict(state)
    again = second.sample()
    torch.testing.assert_close(again["images"], expected["images"])
    torch.testing.assert_close(again["targets"]["heatmap"], expected["targets"]["heatmap"])
    assert expected["images"].shape == (4, 3, 32, 32)
    assert sum(len(o) for o in expected["objects"]) > 0
    # the tune tile (the last) is never sampled
    assert (first.poses().tile < len(store) - 1).all()
