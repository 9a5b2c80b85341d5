"""The int8 map branch that descriptor grids are built with (issue 13: a 26 km² grid in ≤ 5 min).

The map branch runs only offline, over every grid position × orientation, so its cost is the
grid's cost; the node never runs it. Static quantisation (onnxruntime QDQ: int8 weights per
output channel, uint8 activations) runs it 2.5–3.4× faster on this CPU, and what the filter reads,
the descriptor distance z between the camera's embedding and the grid's, moves by a median 0.17
(docs/results/grid_accuracy_v13/README.md, "An int8 map branch") against the grid's own
interpolation error of about 2 at 40 m. The activation ranges are calibrated on map crops of
TRAINING places only, so val stays a test; the export then measures the change in z on val crops
and refuses a branch that moved more than its tolerance.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch
from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static

FORMAT = {"format": "QDQ", "weights": "int8, per output channel", "activations": "uint8, min-max calibrated"}


class _Crops(CalibrationDataReader):
    """Feeds the calibration crops to onnxruntime in fixed batches (the ranges are min-max, so
    the result depends only on the crops, not on the batching)."""

    def __init__(self, input_name: str, crops: torch.Tensor, batch: int = 16):
        self._batches = iter([{input_name: crops[i:i + batch].numpy().astype(np.float32)}
                              for i in range(0, len(crops), batch)])

    def get_next(self):
        return next(self._batches, None)


def quantise_branch(source: Path, target: Path, input_name: str, calibration: torch.Tensor) -> None:
    """Writes ``target``: the float ONNX ``source`` quantised with ``calibration`` (N×3×S×S raw
    0–255 crops) as its activation ranges. The metadata_props are carried over."""
    # onnxruntime logs a suggestion to pre-process the graph (shape inference, fusions) on every
    # call; pre-processing would change the file, and the branch passes the export's check as is.
    logging.disable(logging.WARNING)
    try:
        quantize_static(str(source), str(target), _Crops(input_name, calibration),
                        quant_format=QuantFormat.QDQ, activation_type=QuantType.QUInt8,
                        weight_type=QuantType.QInt8, per_channel=True)
    finally:
        logging.disable(logging.NOTSET)


def distance_change(image_descriptors: np.ndarray, float_descriptors: np.ndarray,
                    int8_descriptors: np.ndarray) -> dict[str, float]:
    """|z_int8 − z_float| at the true pose of each (image, map) pair, from the descriptors of the
    images and of their maps through either branch: how far the quantised branch moves the
    measurement the filter reads (median, p90, max)."""
    z_float, z_int8 = (np.linalg.norm(image_descriptors - d, axis=1) for d in (float_descriptors, int8_descriptors))
    change = np.abs(z_int8 - z_float)
    return {"dz_median": float(np.median(change)), "dz_p90": float(np.percentile(change, 90)),
            "dz_max": float(change.max())}
