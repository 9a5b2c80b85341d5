"""train.detection.network: targets, decoding, heatmap peaks and the loss."""
import numpy as np
import pytest
import torch

from train.detection.metrics import detection_metrics
from train.detection.network import STRIDE, decode, detection_loss, encode_targets, heatmap_peaks


def perfect_outputs(targets):
    """The exported outputs a perfect detector would give for ``targets``."""
    box = targets["box"].clone()
    box[:, :2] *= STRIDE
    box[:, 2:] = box[:, 2:].exp() * STRIDE
    return targets["heatmap"], box


def test_targets_decode_back_to_the_boxes():
    boxes = [np.array([[4.0, 8.0, 20.0, 16.0], [40.0, 40.0, 63.0, 60.0]]), np.zeros((0, 4))]
    targets = encode_targets(boxes, [np.zeros((0, 4))] * 2, 64, 0.15, 0.5)
    assert targets["heatmap"].shape == (2, 1, 16, 16)
    assert int((targets["heatmap"] == 1).sum()) == 2 and int(targets["box_mask"].sum()) == 2
    assert float(targets["heatmap"][1].max()) == 0.0
    found = decode(*perfect_outputs(targets), threshold=0.5)
    np.testing.assert_allclose(found[0][:, 1:], boxes[0], atol=1e-4)  # equal scores: row-major
    assert found[1].shape == (0, 5)
    rows = detection_metrics(found, boxes, [np.zeros((0, 4))] * 2, [0.5])
    assert (rows[0]["precision"], rows[0]["recall"], rows[0]["count_mae"]) == (1.0, 1.0, 0.0)


def test_heatmap_peaks_are_3x3_maxima_above_the_threshold():
    heatmap = torch.zeros(1, 1, 6, 6)
    heatmap[0, 0, 1, 1], heatmap[0, 0, 1, 2] = 0.9, 0.5   # neighbour of a higher cell: no peak
    heatmap[0, 0, 4, 4] = 0.4
    heatmap[0, 0, 4, 1] = 0.2                             # below the threshold
    peaks = heatmap_peaks(heatmap, 0.3)
    assert torch.nonzero(peaks[0, 0]).tolist() == [[1, 1], [4, 4]]


def test_loss_prefers_the_targets_and_skips_ignored_cells():
    boxes = [np.array([[8.0, 8.0, 24.0, 20.0]])]
    ignore = [np.array([[40.0, 40.0, 64.0, 64.0]])]
    targets = encode_targets(boxes, ignore, 64, 0.15, 0.5)
    heatmap, _ = perfect_outputs(targets)
    good_logits = torch.logit(heatmap.clamp(1e-4, 1 - 1e-4))
    box = targets["box"].clone()
    good = detection_loss(good_logits, box, targets, 1.0)
    bad = detection_loss(torch.zeros_like(good_logits), box + 1, targets, 1.0)
    assert float(good["loss"]) < 0.05 < float(bad["loss"])
    assert float(good["box_l1"]) == 0.0 and float(bad["box_l1"]) == pytest.approx(4.0)
    # A confident false detection inside the ignored box costs nothing, outside it does.
    inside, outside = good_logits.clone(), good_logits.clone()
    inside[0, 0, 13, 13] = 5.0
    outside[0, 0, 2, 13] = 5.0
    assert float(detection_loss(inside, box, targets, 1.0)["loss"]) == pytest.approx(
        float(good["loss"]), abs=1e-6)
    assert float(detection_loss(outside, box, targets, 1.0)["loss"]) > float(good["loss"]) + 1
