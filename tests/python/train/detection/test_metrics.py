"""train.detection.metrics: matching detections to buildings."""
import numpy as np
import pytest

from train.detection.metrics import detection_metrics, match


def test_match_counts_false_positives_duplicates_and_ignored():
    truth = np.array([[0.0, 0, 10, 10], [20, 20, 30, 30]])
    ignore = np.array([[40.0, 40, 50, 50]])
    detections = np.array([[0.9, 0, 0, 10, 10],      # right
                           [0.8, 1, 1, 10, 10],      # duplicate of the first: false positive
                           [0.7, 40, 41, 50, 50],    # an ignored object: neither
                           [0.6, 60, 60, 70, 70]])   # nothing there: false positive
    assert match(detections, truth, ignore) == (1, 2, 1)
    rows = detection_metrics([detections], [truth], [ignore], [0.5, 0.85])
    assert rows[0]["precision"] == pytest.approx(1 / 3) and rows[0]["recall"] == 0.5
    assert rows[0]["count_bias"] == 2.0  # the C++ side counts all 4 peaks against 2 objects
    assert rows[1]["precision"] == 1.0 and rows[1]["count_mae"] == 1.0
