"""Detections against map-derived buildings: IoU matching, precision, recall, F1 and count
errors per threshold."""
from __future__ import annotations

import numpy as np


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) IoU of x0, y0, x1, y1 boxes."""
    a, b = np.asarray(a, np.float64).reshape(-1, 4), np.asarray(b, np.float64).reshape(-1, 4)
    w = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    h = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = w * h
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


def match(detections: np.ndarray, truth: np.ndarray, ignore: np.ndarray,
          iou: float = 0.5) -> tuple[int, int, int]:
    """(true positives, false positives, false negatives) of one crop. Greedy in decreasing
    score (as VOC/COCO): a detection takes the unmatched true box it overlaps most if that IoU
    ≥ ``iou``; otherwise, if it overlaps an ignored box by ≥ ``iou``, it is neither right nor
    wrong; otherwise it is a false positive."""
    boxes = detections[:, 1:5]
    overlap = box_iou(boxes, truth)
    overlap_ignored = box_iou(boxes, ignore)
    taken = np.zeros(len(truth), dtype=bool)
    tp = fp = 0
    for d in range(len(boxes)):
        candidates = np.where(taken, -1.0, overlap[d]) if len(truth) else np.empty(0)
        if len(candidates) and candidates.max() >= iou:
            taken[candidates.argmax()] = True
            tp += 1
        elif not (len(ignore) and overlap_ignored[d].max() >= iou):
            fp += 1
    return tp, fp, int(len(truth) - taken.sum())


def detection_metrics(detections: list[np.ndarray], truth: list[np.ndarray],
                      ignore: list[np.ndarray], thresholds, iou: float = 0.5) -> list[dict]:
    """Precision, recall, F1 at IoU ``iou`` and count errors, per score threshold, over crops.
    ``detections`` were decoded at a threshold ≤ min(thresholds). The count is what the C++
    side counts: every peak ≥ the threshold, ignored or not, against the crop's true objects."""
    rows = []
    for threshold in thresholds:
        tp = fp = fn = 0
        found_counts, true_counts = [], []
        for found, true_boxes, skipped in zip(detections, truth, ignore):
            kept = found[found[:, 0] >= threshold]
            t, f, n = match(kept, true_boxes, skipped, iou)
            tp, fp, fn = tp + t, fp + f, fn + n
            found_counts.append(len(kept))
            true_counts.append(len(true_boxes))
        found_counts, true_counts = np.array(found_counts, float), np.array(true_counts, float)
        count_error = found_counts - true_counts
        precision = tp / (tp + fp) if tp + fp else 0.0
        recall = tp / (tp + fn) if tp + fn else 0.0
        spread = found_counts.std() * true_counts.std()
        rows.append({"threshold": float(threshold), "precision": precision, "recall": recall,
                     "f1": 2 * precision * recall / (precision + recall) if tp else 0.0,
                     "true_positives": tp, "false_positives": fp, "false_negatives": fn,
                     "count_mae": float(np.abs(count_error).mean()),
                     "count_bias": float(count_error.mean()),
                     # what a count-based measurement model needs: counts that follow the truth
                     "count_correlation": float(np.mean((found_counts - found_counts.mean())
                                                        * (true_counts - true_counts.mean())) / spread)
                                          if spread > 0 else 0.0})
    return rows
