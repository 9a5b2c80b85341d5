"""Training data of the detector: tiles with their building labels (:class:`BuildingStore`),
colour jitter and the batch sampler of the shared training loop."""
from __future__ import annotations

import math

import numpy as np
import torch

from ..embedding.data import Poses, TileStore, render_poses
from .labels import InstanceTable, crop_objects, load_labels, render_labels, world_to_view
from .network import encode_targets


class BuildingStore:
    """The tiles of one split with their building labels; renders training/evaluation crops
    with their objects."""

    def __init__(self, config: dict, split: str, limit: int | None = None):
        self.tiles = TileStore.from_config(config, split, limit)
        self.labels = load_labels(self.tiles, split, config, limit)
        area_px = self.tiles.gsd ** 2
        det = config["detector"]
        self.min_area_px, self.max_area_px = det["min_area_m2"] / area_px, det["max_area_m2"] / area_px
        self._tables: dict[int, InstanceTable] = {}

    def __len__(self) -> int:
        return len(self.tiles)

    def table(self, tile: int) -> InstanceTable:
        if tile not in self._tables:
            self._tables[tile] = InstanceTable.of(self.labels[tile])
        return self._tables[tile]

    def crops(self, poses: Poses, out_px: int) -> tuple[torch.Tensor, list, list]:
        """(aerial views (N, 3, S, S) float 0–255, objects per view, ignored boxes per view)."""
        images, _ = render_poses(self.tiles, poses, out_px)
        objects, ignored = [None] * len(poses), [None] * len(poses)
        for tile in np.unique(poses.tile):
            rows = np.flatnonzero(poses.tile == tile)
            transform, table = self.tiles.transform(int(tile)), self.table(int(tile))
            crop_labels = render_labels(self.labels[tile], transform, poses[rows], out_px)
            cx, cy = transform.pixel_to_world(table.centroid[:, 0], table.centroid[:, 1])
            for crop, row in zip(crop_labels, rows):
                u, v = world_to_view(cx, cy, poses.x[row], poses.y[row], poses.yaw[row],
                                     poses.footprint[row], out_px)
                objects[row], ignored[row] = crop_objects(crop, table, np.stack([u, v], 1),
                                                          self.min_area_px, self.max_area_px)
        return images, objects, ignored


def colour_jitter(images: torch.Tensor, strength: float, generator: torch.Generator) -> torch.Tensor:
    """Per image: contrast about its mean × U(1 ± s), brightness × U(1 ± s), each channel
    × U(1 ± s/2); clipped to 0–255. Imagery of another day or camera (issue 6's variants)."""
    if strength <= 0:
        return images
    n = len(images)

    def factor(shape, spread):
        return 1 + (torch.rand(shape, generator=generator) * 2 - 1) * spread

    mean = images.mean(dim=(1, 2, 3), keepdim=True)
    out = (images - mean) * factor((n, 1, 1, 1), strength) + mean * factor((n, 1, 1, 1), strength)
    return (out * factor((n, 3, 1, 1), strength / 2)).clamp(0, 255)


class DetectionBatchSampler:
    """Batches of ``data.batch`` crops: random train tile (the first ``len − tune_tiles``; the
    rest choose the threshold), position with the whole crop inside the tile, yaw U[0, 2π),
    footprint × U(scale_range), colour jitter; with their CenterNet targets."""

    def __init__(self, store: BuildingStore, config: dict, seed: int):
        self.store, self.config = store, config
        self.data, self.det = config["data"], config["detector"]
        self.training_tiles = len(store) - self.det["tune_tiles"]
        if self.training_tiles < 1:
            raise ValueError(f"detector.tune_tiles {self.det['tune_tiles']} leaves no training "
                             f"tile of {len(store)}")
        self.rng = np.random.default_rng(seed)
        self.generator = torch.Generator().manual_seed(seed)
        self.margin_m = self.data["footprint_m"] * max(self.det["scale_range"]) / math.sqrt(2)

    def poses(self) -> Poses:
        n, rng = self.data["batch"], self.rng
        tiles = rng.integers(0, self.training_tiles, n)
        x, y = self.store.tiles.sample_centres(tiles, self.margin_m, rng)
        yaw = rng.uniform(0, 2 * math.pi, n)
        footprint = self.data["footprint_m"] * rng.uniform(*self.det["scale_range"], n)
        return Poses(tiles, x, y, yaw, footprint)

    def sample(self) -> dict:
        images, objects, ignored = self.store.crops(self.poses(), self.data["input_px"])
        images = colour_jitter(images, self.det["colour_jitter"], self.generator)
        targets = encode_targets(objects, ignored, self.data["input_px"], self.det["sigma_factor"],
                                 self.det["min_sigma"])
        return {"images": images, "targets": targets, "objects": objects, "ignored": ignored}

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.generator.set_state(state["generator"])
