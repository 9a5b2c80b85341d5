"""The shipped int8 map branch (models/map.onnx, what descriptor grids are built with) against the
float branch it was quantised from (models/map_fp32.onnx; train.embedding.quantise). On N val
places (train.evaluate's poses, seed 2026) the two are compared by what the measurement model
reads, z = |d_image − d_map| at the true pose, and by the val retrieval among the N; then both
branches are timed alternately on one machine (issue 13: the 26 km² grid in ≤ 5 min).

    PYTHONPATH=python .venv/bin/python bench/map_branch_int8.py OUT [N]

Writes OUT/map_branch_int8.json. Results: docs/results/grid_accuracy_v13/README.md."""
import json
import sys
import time
from pathlib import Path

import numpy as np
import onnxruntime
import torch

from train.embedding.export import MAP_FP32, place_views
from train.embedding.model import recall_at_fraction, true_match_ranks
from train.embedding.quantise import distance_change
from train.evaluation.evaluate import OnnxEncoder

MODELS = Path("models")
out = Path(sys.argv[1])
count = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
encoder = OnnxEncoder(MODELS)
images, maps = place_views(encoder.config, "val", count, seed=2026)
image_desc = encoder("image", images)
branches = {"float32": onnxruntime.InferenceSession(str(MODELS / MAP_FP32), providers=["CPUExecutionProvider"]),
            "int8": encoder.sessions["map"]}
result = {"places": count, "int8_bytes": (MODELS / "map.onnx").stat().st_size}
map_desc = {}
for name, session in branches.items():
    encoder.sessions["map"] = session  # in batches: a branch that turns with the map runs four passes per crop
    map_desc[name] = encoder("map", maps)
    result[f"top1_{name}"] = recall_at_fraction(true_match_ranks(image_desc, map_desc[name]), 0.01)
result["z_true_median"] = float(np.median(torch.linalg.norm(image_desc - map_desc["float32"], dim=1).numpy()))
result.update(distance_change(image_desc.numpy(), map_desc["float32"].numpy(), map_desc["int8"].numpy()))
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
out.mkdir(parents=True, exist_ok=True)
(out / "map_branch_int8.json").write_text(json.dumps(result, indent=1))
print(json.dumps(result, indent=1))
