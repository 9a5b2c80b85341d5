"""Position selectivity of the embedding (``python -m train.evaluate position``): does the image
match the map of its own place better than the same block moved by 10–100 m? Train-time shift
negatives (train.embedding.data) exist to make it so; a tracking filter needs it, since where the
map 40 m away matches as well as the true one, the estimate can slide that far."""
from __future__ import annotations

import math

import numpy as np
import torch

from ..embedding.data import TileStore, evaluation_poses, render_poses

POSITION_OFFSETS_M = (10.0, 20.0, 30.0, 45.0, 60.0, 80.0, 100.0)


def evaluate_position(encoder, config: dict, places: int, split: str, seed: int,
                      offsets_m=POSITION_OFFSETS_M, tiles: int | None = None) -> dict:
    """Position selectivity of ``encoder`` at ``places`` random places of ``split``: each image
    against the map at its own pose and at the same yaw moved by each offset (a uniform
    direction, each axis turned towards the tile's middle so the view stays on the tile). A
    tracking filter needs the distance to grow with the offset: where the map 40 m away is as
    near as the true one, the estimate can slide that far (docs/results/tracking_2026-12-24)."""
    store = TileStore.from_config(config, split, tiles)
    poses = evaluation_poses(store, places, config["data"]["footprint_m"], seed)
    input_px = config["data"]["input_px"]
    images, maps = render_poses(store, poses, input_px)
    image_descriptors = encoder("image", images)
    true_distance = torch.linalg.vector_norm(encoder("map", maps) - image_descriptors, dim=1)
    direction = np.random.default_rng(seed + 1).uniform(0, 2 * math.pi, places)
    mean_distance, nearer = {0.0: float(true_distance.mean())}, {}
    for offset in offsets_m:
        _, moved_maps = render_poses(store, store.moved_towards_middle(poses, offset, direction), input_px)
        distance = torch.linalg.vector_norm(encoder("map", moved_maps) - image_descriptors, dim=1)
        mean_distance[offset] = float(distance.mean())
        nearer[offset] = float((distance < true_distance).double().mean())
    return {"split": split, "places": places, "seed": seed, "mean_distance_by_offset_m": mean_distance,
            "moved_map_nearer_by_offset_m": nearer}


def position_summary(result: dict) -> str:
    return "; ".join(f"{offset:g} m: distance {result['mean_distance_by_offset_m'][offset]:.1f}, "
                     f"nearer {100 * nearer:.1f}%" for offset, nearer in result["moved_map_nearer_by_offset_m"].items())
