"""Would an int8 map branch build the grid faster without changing what the filter sees? (issue
13: the 26 km² grid in ≤ 5 min.) The shipped map.onnx is quantised statically (onnxruntime QDQ,
int8 weights per channel, uint8 activations) with the map crops of CALIB train places as its
calibration data; on N val places (train.evaluate's poses, seed 2026) it is compared with the
float branch by what the measurement model reads, z = |d_image − d_map| at the true pose, and by
the val retrieval among the N; then both branches are timed alternately on one machine.

    PYTHONPATH=python .venv/bin/python bench/map_branch_int8.py OUT [N] [CALIB]

Writes OUT/map_int8.onnx (a study file, not shipped) and OUT/map_branch_int8.json.
Results: docs/results/grid_accuracy_v13/README.md."""
import json
import sys
import time
from pathlib import Path

import numpy as np
import onnxruntime
import torch
from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static

from train.embedding.data import TileStore, evaluation_poses, render_poses
from train.embedding.model import recall_at_fraction, true_match_ranks
from train.evaluation.evaluate import OnnxEncoder

MODELS = Path("models")
out = Path(sys.argv[1])
count = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
calibration = int(sys.argv[3]) if len(sys.argv) > 3 else 256
encoder = OnnxEncoder(MODELS)
data = encoder.config["data"]


def place_views(split: str, places: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    store = TileStore.from_config(encoder.config, split)
    return render_poses(store, evaluation_poses(store, places, data["footprint_m"], seed), data["input_px"])


class Calibration(CalibrationDataReader):
    def __init__(self, maps: torch.Tensor, batch: int = 16):
        self.batches = iter([{"map": maps[i:i + batch].numpy()} for i in range(0, len(maps), batch)])

    def get_next(self):
        return next(self.batches, None)


out.mkdir(parents=True, exist_ok=True)
quantised_path = out / "map_int8.onnx"
quantize_static(str(MODELS / "map.onnx"), str(quantised_path), Calibration(place_views("train", calibration, 1)[1]),
                quant_format=QuantFormat.QDQ, activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                per_channel=True)
images, maps = place_views("val", count, 2026)
image_desc = encoder("image", images)
branches = {"float32": encoder.sessions["map"],
            "int8": onnxruntime.InferenceSession(str(quantised_path), providers=["CPUExecutionProvider"])}
result = {"places": count, "calibration_places": calibration, "int8_bytes": quantised_path.stat().st_size}
z = {}
for name, session in branches.items():
    encoder.sessions["map"] = session
    map_desc = encoder("map", maps)
    z[name] = torch.linalg.norm(image_desc - map_desc, dim=1).numpy()
    result[f"top1_{name}"] = recall_at_fraction(true_match_ranks(image_desc, map_desc), 0.01)
dz = np.abs(z["int8"] - z["float32"])
result.update(z_true_median=float(np.median(z["float32"])), dz_median=float(np.median(dz)),
              dz_p90=float(np.percentile(dz, 90)), dz_max=float(dz.max()))
batch = maps[:64].numpy()
speed = {name: [] for name in branches}
for _ in range(3):  # alternated: the machine is shared, so only the ratio within a round counts
    for name, session in branches.items():
        session.run(None, {"map": batch})
        started = time.perf_counter()
        for _ in range(4):
            session.run(None, {"map": batch})
        speed[name].append(4 * len(batch) / (time.perf_counter() - started))
result["views_per_s"] = {name: [round(v) for v in values] for name, values in speed.items()}
result["speedup_per_round"] = [round(q / f, 2) for q, f in zip(speed["int8"], speed["float32"])]
(out / "map_branch_int8.json").write_text(json.dumps(result, indent=1))
print(json.dumps(result, indent=1))
