"""The detector's config defaults and its task for the shared training loop (train.training),
scored on held-out tune tiles (F1 at the best threshold), never on val."""
from __future__ import annotations

import math

import numpy as np
import torch

from ..embedding.data import Poses
from ..terrain import terrain_map
from ..training.task import Task
from .data import BuildingStore, DetectionBatchSampler
from .metrics import detection_metrics
from .network import Detector, OBJECT_CLASSES, decode, detection_loss


# Every key a detector run may read (config.merge rejects others).
DEFAULTS: dict = {
    "task": "detector",
    "seed": 0,
    "data": {
        "root": None, "cache_dir": None,  # as train.core.config.DEFAULTS
        "tile_gsd_m": 0.9,
        "downsample": 1,        # full resolution: footprints of ~10 m are ~11 px
        "footprint_m": 115.2,   # the embedding's camera square (models/model.yaml)
        "input_px": 128,        # 0.9 m/px
        "batch": 16,
    },
    "model": {
        "widths": [16, 32, 64, 128],   # stem, then stages at strides 4, 8, 16
        "blocks": [1, 1, 1],
        "head_width": 32,
        # aerial channel statistics of the embedding's image branch (models/model.yaml)
        "mean": [0.238, 0.248, 0.223], "std": [0.151, 0.144, 0.146],
    },
    "detector": {
        # The objects the map side counts (train.terrain_map): smaller components are
        # decoding specks, larger ones mostly merged blocks (docs/detection.md), ignored.
        "min_area_m2": terrain_map.DEFAULT_MIN_AREA_M2,
        "max_area_m2": terrain_map.DEFAULT_MAX_AREA_M2,
        "tune_tiles": 50,        # last train tiles: never trained on, choose the threshold
        "scale_range": [0.9, 1.1],
        "colour_jitter": 0.2,
        "sigma_factor": 0.15,    # heatmap Gaussian σ = max(min_sigma, factor × mean box side)
        "min_sigma": 0.5,        # cells
    },
    "loss": {"box_weight": 1.0},  # L1 of (dx, dy, log w, log h) relative to the focal loss
    "train": {
        "steps": 3000, "lr": 2.0e-3, "schedule": "cosine", "warmup_steps": 100,
        "min_lr_ratio": 0.01, "weight_decay": 1.0e-4, "bf16": False, "channels_last": False,
        "threads": 1, "log_every": 10, "checkpoint_every": 100, "val_every": 500,
        "val_crops": 200, "val_tiles": None, "train_tiles": None,
        "init_from": None,  # a run to warm-start from (train.training.trainer.warm_start)
    },
}


THRESHOLDS = np.round(np.arange(0.1, 0.91, 0.05), 2)


@torch.no_grad()
def detect_crops(predict, store: BuildingStore, config: dict, crops: int, seed: int,
                 tiles: np.ndarray | None, threshold: float, chunk: int = 100) -> dict:
    """Detections (decoded at ``threshold``), objects and ignored boxes of ``crops``
    unaugmented crops (random tile among ``tiles`` (default all), position, yaw; nominal
    footprint) through ``predict(images) → (heatmap, box)``."""
    rng = np.random.default_rng(seed)
    footprint, input_px = config["data"]["footprint_m"], config["data"]["input_px"]
    tiles = np.arange(len(store)) if tiles is None else np.asarray(tiles)
    chosen = tiles[rng.integers(0, len(tiles), crops)]
    x, y = store.tiles.sample_centres(chosen, footprint / math.sqrt(2), rng)
    poses = Poses(chosen, x, y, rng.uniform(0, 2 * math.pi, crops), np.full(crops, footprint))
    found = {"detections": [], "objects": [], "ignored": []}
    for start in range(0, crops, chunk):
        images, objects, ignored = store.crops(poses[start:start + chunk], input_px)
        heatmap, box = (torch.as_tensor(np.asarray(v)) for v in predict(images))
        found["detections"] += decode(heatmap, box, threshold)
        found["objects"] += objects
        found["ignored"] += ignored
    found["tiles"], found["poses"] = len(np.unique(chosen)), poses
    return found


def evaluate(predict, store: BuildingStore, config: dict, crops: int, seed: int,
             tiles: np.ndarray | None = None, thresholds=THRESHOLDS, ious=(0.5,)) -> dict:
    """Precision/recall/F1 and count errors of ``predict`` on the crops of
    :func:`detect_crops`, per threshold, at the first of ``ious`` (``by_threshold``) and at
    each of them (``by_iou``: {iou: rows})."""
    found = detect_crops(predict, store, config, crops, seed, tiles, float(min(thresholds)))
    by_iou = {float(iou): detection_metrics(found["detections"], found["objects"],
                                            found["ignored"], thresholds, iou) for iou in ious}
    counts = np.array([len(o) for o in found["objects"]], dtype=np.float64)
    return {"crops": crops, "seed": seed, "tiles": found["tiles"], "iou": float(ious[0]),
            "objects_per_crop": float(counts.mean()),
            # the count error of the best constant guess (the median), for scale
            "constant_count_mae": float(np.abs(counts - np.median(counts)).mean()),
            "ignored_per_crop": float(np.mean([len(i) for i in found["ignored"]])),
            "by_threshold": by_iou[float(ious[0])], "by_iou": by_iou}


def best_threshold(result: dict) -> dict:
    """The row of ``result['by_threshold']`` with the highest F1."""
    return max(result["by_threshold"], key=lambda row: row["f1"])


class DetectorTask(Task):
    """train.train's task: CenterNet batches of aerial crops with map-derived buildings; the
    curve is scored on the held-out tune tiles (F1 at the best threshold), never on val."""

    name = "detector"
    defaults = DEFAULTS
    metrics = {"tune_f1": "F1 (tune tiles)", "tune_precision": "precision",
               "tune_recall": "recall"}
    metrics_axis = "IoU 0.5, best threshold (%)"
    loss_label = "focal + box L1"

    def train_data(self, config: dict) -> BuildingStore:
        return BuildingStore(config, "train", config["train"]["train_tiles"])

    def build(self, config: dict) -> Detector:
        return Detector(config["model"], len(OBJECT_CLASSES), config["loss"]["box_weight"])

    def sampler(self, data: BuildingStore, config: dict, seed: int) -> DetectionBatchSampler:
        return DetectionBatchSampler(data, config, seed)

    def samples_per_step(self, config: dict) -> int:
        return config["data"]["batch"]

    def forward(self, net, batch, device, channels_last):
        images = batch["images"].to(device, non_blocking=True)
        if channels_last:
            images = images.contiguous(memory_format=torch.channels_last)
        return net(images)  # training mode: (logits, raw box)

    def loss(self, model, output, batch, device):
        targets = {key: value.to(device) for key, value in batch["targets"].items()}
        return detection_loss(*output, targets, model.box_weight)["loss"]

    def validator(self, config: dict):
        store = BuildingStore(config, "train", config["train"]["train_tiles"])
        tune = np.arange(len(store) - config["detector"]["tune_tiles"], len(store))
        crops = config["train"]["val_crops"]

        def validate(model: torch.nn.Module) -> dict[str, float]:
            device = next(model.parameters()).device
            result = evaluate(lambda images: [v.cpu() for v in model(images.to(device))],
                              store, config, crops, config["seed"], tune)
            best = best_threshold(result)
            return {"tune_f1": best["f1"], "tune_precision": best["precision"],
                    "tune_recall": best["recall"]}
        return validate


TASK = DetectorTask()
