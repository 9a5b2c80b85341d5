"""How alike is a map crop to itself turned by k·45°, in pixels (issue 13: the embedding's
half-turn target)? For N random val places (train.evaluate's poses, seed 2026), the map crop at
the place's yaw and at yaw + k·45° is rendered at 32 px, each standardised, and compared by
normalised correlation; a place counts as self-alike at offset k when its own turned crop
correlates better with its crop than the best of the N − 1 other places at the same yaw. This
says how often the map itself looks alike turned (a pixel correlation, not a bound on what a
network can tell apart): where the share is small, a rotated-pair recall far above it is the
embedding's failure, not the data's symmetry.

    cd python && PYTHONPATH=. ../.venv/bin/python ../bench/half_turn_symmetry.py [N]

Results: models/README.md ("Limitations")."""
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from train.core.config import DEFAULTS, merge
from train.embedding.data import Poses, TileStore, evaluation_poses, render_poses

PIXELS = 32
count = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
config = merge(DEFAULTS, yaml.safe_load((Path(__file__).resolve().parents[1] / "python/train/configs/v3.yaml").read_text()))
store = TileStore.from_config(config, "val")
poses = evaluation_poses(store, count, config["data"]["footprint_m"], 2026)
crops = []
for k in range(8):
    turned = Poses(poses.tile, poses.x, poses.y, poses.yaw + k * math.pi / 4, poses.footprint)
    flat = render_poses(store, turned, PIXELS)[1].reshape(count, -1).numpy()
    flat = (flat - flat.mean(1, keepdims=True)) / (flat.std(1, keepdims=True) + 1e-6)
    crops.append(flat / math.sqrt(flat.shape[1]))
similarity = crops[0] @ crops[0].T
np.fill_diagonal(similarity, -np.inf)
best_other = similarity.max(axis=1)
print(f"{count} val places, map crops at {PIXELS} px; median correlation with another place: "
      f"{np.median((crops[0] * np.roll(crops[0], 1, axis=0)).sum(1)):.3f}")
for k in range(1, 8):
    own = (crops[0] * crops[k]).sum(1)
    print(f"turned by {45 * k:3d}°: median correlation {np.median(own):.3f}; "
          f"more alike than the best other place: {100 * np.mean(own > best_other):.1f}%")
