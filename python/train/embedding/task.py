"""The embedding's training task (paper 1 §IV.B) for the shared loop (train.training.trainer):
triplet batches of (aerial, map) views, loss eq. 1, validation by top-k% recall."""
from __future__ import annotations

import math

import torch

from ..core.config import DEFAULTS
from ..training.task import Task, to_input
from .data import Poses, TileStore, TripletBatchSampler, evaluation_poses, render_poses
from .from_export import load_export
from .model import EmbeddingModel, recall_at_fraction, true_match_ranks


@torch.no_grad()
def describe(branch: torch.nn.Module, views: torch.Tensor, chunk: int = 250) -> torch.Tensor:
    device = next(branch.parameters()).device
    return torch.cat([branch(views[i:i + chunk].to(device)).cpu()
                      for i in range(0, len(views), chunk)])


@torch.no_grad()
def validation_recall(model: EmbeddingModel, images, maps, turned_maps=()) -> dict:
    """Top-1% and top-5% recall of val pairs and, given the same places' maps turned by other
    multiples of 45° (``turned_maps``, one batch per offset), the share of places whose true
    orientation is the nearest (the caller puts the model in eval mode)."""
    image_desc, map_desc = describe(model.image, images), describe(model.map, maps)
    ranks = true_match_ranks(image_desc, map_desc)
    metrics = {"val_top1": recall_at_fraction(ranks, 0.01),
               "val_top5": recall_at_fraction(ranks, 0.05)}
    if len(turned_maps):
        distances = torch.stack([torch.linalg.vector_norm(describe(model.map, m) - image_desc, dim=1)
                                 for m in (maps, *turned_maps)], dim=1)
        metrics["val_orient"] = (distances.argmin(1) == 0).double().mean().item()
    return metrics


class EmbeddingTask(Task):
    """Paper 1 §IV.B: triplet batches of (aerial, map) views, loss eq. 1, val top-k% recall."""

    name = "embedding"
    defaults = DEFAULTS
    metrics = {"val_top1": "top-1%", "val_top5": "top-5%", "val_orient": "true 45° bin nearest"}
    metrics_axis = "recall (%)"
    loss_label = "loss (eq. 1)"

    def train_data(self, config: dict) -> TileStore:
        return TileStore.from_config(config, "train", config["train"]["train_tiles"])

    def build(self, config: dict) -> EmbeddingModel:
        return EmbeddingModel.build(config)

    def sampler(self, data: TileStore, config: dict, seed: int) -> TripletBatchSampler:
        return TripletBatchSampler(data, config, seed)

    def samples_per_step(self, config: dict) -> int:
        return config["data"]["locations"] * config["data"]["views"]

    def forward(self, net, batch, device, channels_last):
        images = to_input(batch["images"].to(device, non_blocking=True), channels_last)
        maps = to_input(batch["maps"].to(device, non_blocking=True), channels_last)
        return net(images, maps)

    def loss(self, model, output, batch, device):
        return model.loss(output, batch["location"].to(device))

    def load_export(self, model, directory, sampler, config):
        # One training batch for the BatchNorm statistics, the sampler's stream left as it was.
        state = sampler.state_dict()
        batch = sampler.sample()
        sampler.load_state_dict(state)
        return load_export(model, directory, batch["images"], batch["maps"])

    def validator(self, config: dict):
        tcfg = config["train"]
        val_store = TileStore.from_config(config, "val", tcfg["val_tiles"])
        input_px = config["data"]["input_px"]
        poses = evaluation_poses(val_store, tcfg["val_pairs"], config["data"]["footprint_m"],
                                 config["seed"])
        images, maps = render_poses(val_store, poses, input_px)
        turned = [render_poses(val_store, Poses(poses.tile, poses.x, poses.y,
                                                poses.yaw + k * math.pi / 4, poses.footprint),
                               input_px)[1] for k in range(1, 8)]
        return lambda model: validation_recall(model, images, maps, turned)


TASK = EmbeddingTask()
