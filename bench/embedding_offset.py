"""Is the embedding's best match offset from the true position? At random places of a split, the
image against the map moved on a square lattice around the true pose (same yaw); the offset of
the nearest map, averaged over places, is the embedding's systematic position error (a
registration or rendering convention would show as a mean far from 0).

    PYTHONPATH=python .venv/bin/python bench/embedding_offset.py [--split train] [--places 400]

Prints the mean offset (map frame x/y, and body frame forward/left) with its standard error,
and the median. Results: docs/results/tracking_2026-12-25."""
import argparse
from pathlib import Path

import numpy as np
import torch

from train.embedding.data import Poses, TileStore, evaluation_poses, render_poses
from train.evaluation.evaluate import OnnxEncoder

root = Path(__file__).resolve().parents[1]
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--models", type=Path, default=root / "models")
parser.add_argument("--split", default="train")
parser.add_argument("--places", type=int, default=400)
parser.add_argument("--tiles", type=int, default=200, help="the first N tiles of the split")
parser.add_argument("--reach-m", type=float, default=15.0)
parser.add_argument("--step-m", type=float, default=3.0)
parser.add_argument("--seed", type=int, default=7)
args = parser.parse_args()

encoder = OnnxEncoder(args.models)
config = encoder.config
store = TileStore.from_config(config, args.split, args.tiles)
poses = evaluation_poses(store, args.places, config["data"]["footprint_m"], args.seed)
input_px = config["data"]["input_px"]
images, _ = render_poses(store, poses, input_px)
image_descriptors = encoder("image", images)
offsets = np.arange(-args.reach_m, args.reach_m + 1e-9, args.step_m)
distance = np.empty((args.places, len(offsets), len(offsets)))
for a, dx in enumerate(offsets):
    for b, dy in enumerate(offsets):
        moved = Poses(poses.tile, poses.x + dx, poses.y + dy, poses.yaw, poses.footprint)
        _, maps = render_poses(store, moved, input_px)
        distance[:, a, b] = torch.linalg.vector_norm(encoder("map", maps) - image_descriptors, dim=1).numpy()
nearest = distance.reshape(args.places, -1).argmin(axis=1)
dx, dy = offsets[nearest // len(offsets)], offsets[nearest % len(offsets)]
forward = np.cos(poses.yaw) * dx + np.sin(poses.yaw) * dy
left = -np.sin(poses.yaw) * dx + np.cos(poses.yaw) * dy
se = np.sqrt(args.places)
print(f"{args.split}, {args.places} places, lattice ±{args.reach_m:g} m every {args.step_m:g} m: nearest map's offset")
print(f"  map frame x {dx.mean():+.2f} ± {dx.std() / se:.2f} m, y {dy.mean():+.2f} ± {dy.std() / se:.2f} m "
      f"(median {np.median(dx):+.1f} / {np.median(dy):+.1f})")
print(f"  body frame forward {forward.mean():+.2f} ± {forward.std() / se:.2f} m, left {left.mean():+.2f} ± {left.std() / se:.2f} m")
