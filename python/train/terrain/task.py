"""The terrain classifier's config defaults and its task for the shared training loop
(train.training), with patch accuracy and the confusion matrix for validation."""
from __future__ import annotations

import numpy as np
import torch.nn.functional as F

from ..training.task import Task
from .classes import CLASSES
from .network import TerrainNet, predict_patches
from .patches import PatchSampler, decoded_tiles, even_patches, grid_side


DEFAULTS: dict = {
    "task": "terrain",
    "seed": 0,
    "data": {
        "root": None,            # None: train.core.config.data_root()
        "cache_dir": None,       # None: REPO_ROOT/build/cache
        "tile_gsd_m": 0.9,       # native resolution of the tiles: patches are cut at it
        "crop_px": 60,           # training crop: a 9×9 grid of 28×28 patches (28 + 4·8 px)
        "batch": 32,             # crops per step
        # Camera-vs-archive augmentation: the 8 flips/rotations by 90° (valid for nadir
        # patches), brightness/contrast/per-channel gains ~ U(1 ± value), pixel noise N(0, σ).
        "brightness": 0.2,
        "contrast": 0.2,
        "channel_gain": 0.08,
        "noise": 3.0,
    },
    "model": {
        "widths": [32, 64, 128],  # conv5 → pool → conv3 → pool → conv5 ("dense") → 1×1
        "dropout": 0.2,
        "input_px": 128,          # the exported model's input side (camera crop)
        # Aerial channel statistics of every 10th train tile (as configs/skeleton.yaml).
        "mean": [0.238, 0.248, 0.223],
        "std": [0.151, 0.144, 0.146],
    },
    "train": {
        "steps": 3000,
        "lr": 2.0e-3,
        "schedule": "cosine",
        "warmup_steps": 100,
        "min_lr_ratio": 0.01,
        "weight_decay": 1.0e-4,
        "bf16": False,
        "channels_last": False,
        "threads": 1,
        "log_every": 10,
        "checkpoint_every": 250,
        "val_every": 250,
        "val_per_tile": 20,       # validation patches per val tile, evenly over the tiles
        "val_tiles": 100,         # the first N val tiles (None: all)
        "train_tiles": None,      # None: all train tiles
        "init_from": None,        # a run to warm-start from (train.training.trainer.warm_start)
    },
}


def confusion_matrix(labels, predictions, classes: int = len(CLASSES)) -> np.ndarray:
    """(C, C) counts: row = true class, column = predicted class."""
    labels, predictions = np.asarray(labels).ravel(), np.asarray(predictions).ravel()
    return np.bincount(labels * classes + predictions,
                       minlength=classes * classes).reshape(classes, classes)


def accuracy_summary(confusion: np.ndarray) -> dict:
    """Overall accuracy, mean per-class accuracy (recall) and per-class recall, precision and
    support from a confusion matrix; a class absent from the truth has recall None."""
    confusion = np.asarray(confusion, np.int64)
    support, predicted = confusion.sum(1), confusion.sum(0)
    diagonal = np.diag(confusion)
    recall = [float(d / s) if s else None for d, s in zip(diagonal, support)]
    precision = [float(d / p) if p else None for d, p in zip(diagonal, predicted)]
    present = [r for r in recall if r is not None]
    return {"accuracy": float(diagonal.sum() / max(1, confusion.sum())),
            "mean_class_accuracy": float(np.mean(present)) if present else 0.0,
            "per_class": {name: {"accuracy": r, "precision": p, "support": int(s)}
                          for name, r, p, s in zip(CLASSES, recall, precision, support)},
            "confusion": confusion.tolist()}


class TerrainTask(Task):
    name = "terrain"
    defaults = DEFAULTS
    metrics = {"val_accuracy": "patch accuracy", "val_mean_class_accuracy": "mean class accuracy"}
    metrics_axis = "val accuracy (%)"
    loss_label = "cross-entropy"

    def train_data(self, config: dict) -> np.ndarray:
        return decoded_tiles(config, "train", config["train"]["train_tiles"])

    def build(self, config: dict) -> TerrainNet:
        return TerrainNet(config)

    def sampler(self, data, config, seed) -> PatchSampler:
        return PatchSampler(data, config, seed)

    def samples_per_step(self, config: dict) -> int:
        """Labelled patches per step."""
        return config["data"]["batch"] * grid_side(config["data"]["crop_px"]) ** 2

    def forward(self, net, batch, device, channels_last):
        return net(batch["crops"].to(device), dense=False)

    def loss(self, model, output, batch, device):
        return F.cross_entropy(output.float(), batch["labels"].to(device))

    def validator(self, config: dict):
        tcfg = config["train"]
        patches, labels = even_patches(decoded_tiles(config, "val", tcfg["val_tiles"]),
                                       tcfg["val_per_tile"], config["seed"])

        def validate(model: TerrainNet) -> dict:
            summary = accuracy_summary(confusion_matrix(labels.numpy(), predict_patches(model, patches)))
            return {"val_accuracy": summary["accuracy"],
                    "val_mean_class_accuracy": summary["mean_class_accuracy"]}
        return validate


TASK = TerrainTask()
