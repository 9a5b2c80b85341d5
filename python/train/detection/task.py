"""Building detector: the object detection of the second reference paper (issue 7).

The paper counts YOLOv3 detections trained on xView; here the objects are what the map shows
as objects, building footprints, and the labels come for free from the map half of each train
tile (train.map_classes: building pixels → connected components). The detector is a compact
CenterNet ("Objects as Points", Zhou et al. 2019): a centre heatmap per class trained with the
penalty-reduced focal loss, plus a box (offset and size) regressed at each centre. The C++
side only counts heatmap peaks (docs/model_format.md, "Object detector"); the boxes give the
precision and recall at IoU 0.5 reported here. Data, label quality and results:
docs/detection.md.

    python -m train.train --config train/configs/detector.yaml --out ../runs/detector-1000
    python -m train.export --run ../runs/detector-1000       (threshold, models/detector.onnx)
    python -m train.evaluate detector --models ../models     (models/detector_val.json)
    python -m train.detector [--figure PNG] [--models ../models]   (label statistics)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnxruntime
import torch
import torch.nn.functional as F
import yaml
from scipy import ndimage
from torch import nn
from tqdm import tqdm

from ..terrain import classes as map_classes
from ..terrain import terrain_map
from ..core.atomic import atomic_path, write_text
from ..core.config import CONFIG_DIR, cache_dir, data_root, merge
from ..embedding.data import Poses, TileStore, evaluation_poses, render_poses
from ..training.onnx_io import (ExportError, dense_model_metadata, export_branch, load_run, read_metadata,
                      sha256, weights_version)
from ..core.geometry import GeoTransform, view_affines
from ..embedding.model import BasicBlock, conv_bn
from ..training.task import Task

STRIDE = 4  # stem (stride 2) + first stage (stride 2): an output cell is 4 × 4 input pixels
OBJECT_CLASSES = ("building",)

# Every key a detector run may read (config.merge rejects others).
DEFAULTS: dict = {
    "task": "detector",
    "seed": 0,
    "data": {
        "root": None, "cache_dir": None,  # as train.config.DEFAULTS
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
        "init_from": None,  # a run to warm-start from (train.train.warm_start)
    },
}


class Detector(nn.Module):
    """A small ResNet down to stride 4·2^(S−1), a top-down path (nearest upsampling + lateral
    1×1, as a feature pyramid) back to stride 4, then two 1×1 heads: centre heatmap logits per
    class and a box (dx, dy, log w, log h in cells) per cell. Raw 0–255 RGB in; the
    normalisation is inside the graph like the other exported models."""

    def __init__(self, config: dict, classes: int = 1, box_weight: float = 1.0):
        super().__init__()
        self.box_weight = box_weight
        widths, head = config["widths"], config["head_width"]
        if len(config["blocks"]) != len(widths) - 1:
            raise ValueError("model.blocks needs one entry per stage (len(widths) − 1)")
        self.register_buffer("mean", torch.tensor(config["mean"]).view(1, 3, 1, 1) * 255)
        self.register_buffer("std", torch.tensor(config["std"]).view(1, 3, 1, 1) * 255)
        self.stem = nn.Sequential(conv_bn(3, widths[0], 3, 2), nn.ReLU(inplace=True))
        stages, channels = [], widths[0]
        for width, count in zip(widths[1:], config["blocks"]):
            blocks = [BasicBlock(channels, width, 2)]
            blocks += [BasicBlock(width, width, 1) for _ in range(count - 1)]
            stages.append(nn.Sequential(*blocks))
            channels = width
        self.stages = nn.ModuleList(stages)
        self.laterals = nn.ModuleList(nn.Conv2d(width, head, 1) for width in widths[1:])
        self.smooth = nn.Sequential(nn.Conv2d(head, head, 3, padding=1), nn.ReLU(inplace=True))
        self.heatmap = nn.Conv2d(head, classes, 1)
        self.box = nn.Conv2d(head, 4, 1)
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")
                if module.bias is not None:
                    nn.init.zeros_(module.bias)
        # CenterNet's prior: every cell starts at p ≈ 0.01, so the many negatives do not
        # swamp the first steps of the focal loss.
        nn.init.normal_(self.heatmap.weight, std=0.001)
        nn.init.constant_(self.heatmap.bias, -math.log(99.0))
        nn.init.normal_(self.box.weight, std=0.001)

    def raw(self, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(heatmap logits N×K×h×w, box N×4×h×w: dx, dy, log w, log h, all in cells)."""
        x = self.stem((rgb - self.mean) / self.std)
        features = []
        for stage in self.stages:
            x = stage(x)
            features.append(x)
        top = self.laterals[-1](features[-1])
        for lateral, feature in zip(reversed(self.laterals[:-1]), reversed(features[:-1])):
            top = F.interpolate(top, scale_factor=2.0, mode="nearest") + lateral(feature)
        top = self.smooth(top)
        return self.heatmap(top), self.box(top)

    def forward(self, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """In eval mode the exported contract: ``heatmap`` N×K×h×w in [0, 1] and ``box``
        N×4×h×w, channels (dx, dy, w, h) in input pixels: the box centre is the cell centre +
        (dx, dy). In training mode :meth:`raw`, what the loss takes (and what a
        DistributedDataParallel wrapper must return)."""
        logits, box = self.raw(rgb)
        if self.training:
            return logits, box
        if logits.dtype != torch.float32:  # bf16 under autocast; the fp32 export emits no Cast
            logits, box = logits.float(), box.float()
        return torch.sigmoid(logits), torch.cat([box[:, :2], box[:, 2:].exp()], 1) * STRIDE


# --- targets ------------------------------------------------------------------------------

def encode_targets(boxes: list[np.ndarray], ignore: list[np.ndarray], input_px: int,
                   sigma_factor: float, min_sigma: float) -> dict[str, torch.Tensor]:
    """Dense CenterNet targets for a batch. ``boxes[i]``: (M, 4) x0, y0, x1, y1 in input
    pixels (pixel-edge coordinates) of the objects of crop i; ``ignore[i]``: boxes whose cells
    take no negative loss (objects the crop shows only in part, see :func:`crop_objects`).

    heatmap (N, 1, h, w): at each object's centre cell 1, around it a Gaussian of σ =
    max(min_sigma, sigma_factor × mean box side) cells; elementwise max over objects.
    box (N, 4, h, w) and box_mask (N, h, w): regression targets (dx, dy: box centre − cell
    centre; log w, log h; all in cells) at the centre cells only. ignore (N, 1, h, w)."""
    cells = input_px // STRIDE
    n = len(boxes)
    heatmap = torch.zeros(n, 1, cells, cells)
    box = torch.zeros(n, 4, cells, cells)
    box_mask = torch.zeros(n, cells, cells, dtype=torch.bool)
    ignore_mask = torch.zeros(n, 1, cells, cells, dtype=torch.bool)
    grid = torch.arange(cells, dtype=torch.float32)
    for i, (objects, skipped) in enumerate(zip(boxes, ignore)):
        for x0, y0, x1, y1 in np.asarray(skipped, dtype=np.float64).reshape(-1, 4) / STRIDE:
            ignore_mask[i, 0, int(y0):math.ceil(y1), int(x0):math.ceil(x1)] = True
        objects = torch.as_tensor(np.asarray(objects, dtype=np.float32).reshape(-1, 4)) / STRIDE
        if not len(objects):
            continue
        cx, cy = (objects[:, 0] + objects[:, 2]) / 2, (objects[:, 1] + objects[:, 3]) / 2
        w, h = objects[:, 2] - objects[:, 0], objects[:, 3] - objects[:, 1]
        col = cx.floor().clamp(0, cells - 1)
        row = cy.floor().clamp(0, cells - 1)
        sigma = torch.clamp(sigma_factor * (w + h) / 2, min=min_sigma)
        gauss = torch.exp(-((grid.view(1, 1, -1) - col.view(-1, 1, 1)) ** 2
                            + (grid.view(1, -1, 1) - row.view(-1, 1, 1)) ** 2)
                          / (2 * sigma.view(-1, 1, 1) ** 2))
        heatmap[i, 0] = gauss.amax(0)
        r, c = row.long(), col.long()
        box[i, :, r, c] = torch.stack([cx - (col + 0.5), cy - (row + 0.5),
                                       w.clamp(min=0.25).log(), h.clamp(min=0.25).log()])
        box_mask[i, r, c] = True
    return {"heatmap": heatmap, "box": box, "box_mask": box_mask, "ignore": ignore_mask}


def detection_loss(logits: torch.Tensor, box: torch.Tensor, targets: dict,
                   box_weight: float) -> dict[str, torch.Tensor]:
    """CenterNet's loss: penalty-reduced pixel-wise focal loss on the heatmap (α = 2, β = 4;
    Zhou et al. 2019, eq. 1) plus ``box_weight`` × L1 on (dx, dy, log w, log h) at the centre
    cells, both averaged over the objects of the batch. Negative cells inside an ignored box
    contribute nothing."""
    logits, box = logits.float(), box.float()
    target = targets["heatmap"]
    positive = target >= 1.0
    log_p, log_not_p = F.logsigmoid(logits), F.logsigmoid(-logits)
    p = torch.sigmoid(logits)
    pos_term = ((1 - p) ** 2 * log_p)[positive].sum()
    negative = ~positive & ~targets["ignore"]
    neg_term = ((1 - target) ** 4 * p ** 2 * log_not_p)[negative].sum()
    count = positive.sum().clamp(min=1)
    focal = -(pos_term + neg_term) / count
    mask = targets["box_mask"]
    regression = (box.permute(0, 2, 3, 1)[mask] - targets["box"].permute(0, 2, 3, 1)[mask])
    box_l1 = regression.abs().sum() / count
    return {"loss": focal + box_weight * box_l1, "focal": focal.detach(), "box_l1": box_l1.detach()}


# --- decoding and metrics -------------------------------------------------------------------

def heatmap_peaks(heatmap: torch.Tensor, threshold: float) -> torch.Tensor:
    """Boolean N×K×h×w: cells that are the maximum of their 3×3 neighbourhood with a value
    ≥ ``threshold``, the rule the C++ side counts by (docs/model_format.md)."""
    pooled = F.max_pool2d(heatmap, 3, stride=1, padding=1)
    return (heatmap == pooled) & (heatmap >= threshold)


def decode(heatmap: torch.Tensor, box: torch.Tensor, threshold: float) -> list[np.ndarray]:
    """Per image, (M, 5) detections (score, x0, y0, x1, y1 in input pixels) of class 0,
    sorted by decreasing score, from the exported outputs."""
    peaks = heatmap_peaks(heatmap[:, :1], threshold)[:, 0]
    detections = []
    for i in range(len(heatmap)):
        rows, cols = torch.nonzero(peaks[i], as_tuple=True)
        score = heatmap[i, 0, rows, cols]
        dx, dy, w, h = box[i, :, rows, cols]
        cx, cy = (cols + 0.5) * STRIDE + dx, (rows + 0.5) * STRIDE + dy
        found = torch.stack([score, cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 1)
        detections.append(found[torch.argsort(score, descending=True, stable=True)].double().numpy())
    return detections


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) IoU of x0, y0, x1, y1 boxes."""
    a, b = np.asarray(a, np.float64).reshape(-1, 4), np.asarray(b, np.float64).reshape(-1, 4)
    w = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    h = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = w * h
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


def match(detections: np.ndarray, truth: np.ndarray, ignore: np.ndarray,
          iou: float = 0.5) -> tuple[int, int, int]:
    """(true positives, false positives, false negatives) of one crop. Greedy in decreasing
    score (as VOC/COCO): a detection takes the unmatched true box it overlaps most if that IoU
    ≥ ``iou``; otherwise, if it overlaps an ignored box by ≥ ``iou``, it is neither right nor
    wrong; otherwise it is a false positive."""
    boxes = detections[:, 1:5]
    overlap = box_iou(boxes, truth)
    overlap_ignored = box_iou(boxes, ignore)
    taken = np.zeros(len(truth), dtype=bool)
    tp = fp = 0
    for d in range(len(boxes)):
        candidates = np.where(taken, -1.0, overlap[d]) if len(truth) else np.empty(0)
        if len(candidates) and candidates.max() >= iou:
            taken[candidates.argmax()] = True
            tp += 1
        elif not (len(ignore) and overlap_ignored[d].max() >= iou):
            fp += 1
    return tp, fp, int(len(truth) - taken.sum())


def detection_metrics(detections: list[np.ndarray], truth: list[np.ndarray],
                      ignore: list[np.ndarray], thresholds, iou: float = 0.5) -> list[dict]:
    """Precision, recall, F1 at IoU ``iou`` and count errors, per score threshold, over crops.
    ``detections`` were decoded at a threshold ≤ min(thresholds). The count is what the C++
    side counts: every peak ≥ the threshold, ignored or not, against the crop's true objects."""
    rows = []
    for threshold in thresholds:
        tp = fp = fn = 0
        found_counts, true_counts = [], []
        for found, true_boxes, skipped in zip(detections, truth, ignore):
            kept = found[found[:, 0] >= threshold]
            t, f, n = match(kept, true_boxes, skipped, iou)
            tp, fp, fn = tp + t, fp + f, fn + n
            found_counts.append(len(kept))
            true_counts.append(len(true_boxes))
        found_counts, true_counts = np.array(found_counts, float), np.array(true_counts, float)
        count_error = found_counts - true_counts
        precision = tp / (tp + fp) if tp + fp else 0.0
        recall = tp / (tp + fn) if tp + fn else 0.0
        spread = found_counts.std() * true_counts.std()
        rows.append({"threshold": float(threshold), "precision": precision, "recall": recall,
                     "f1": 2 * precision * recall / (precision + recall) if tp else 0.0,
                     "true_positives": tp, "false_positives": fp, "false_negatives": fn,
                     "count_mae": float(np.abs(count_error).mean()),
                     "count_bias": float(count_error.mean()),
                     # what a count-based measurement model needs: counts that follow the truth
                     "count_correlation": float(np.mean((found_counts - found_counts.mean())
                                                        * (true_counts - true_counts.mean())) / spread)
                                          if spread > 0 else 0.0})
    return rows


# --- labels from the map ------------------------------------------------------------------

def building_labels(map_rgb: np.ndarray) -> np.ndarray:
    """H×W uint16 instance labels (0: no building) of an H×W×3 map image: the connected
    components of :func:`train.map_classes.building_instances` (the same ``ndimage.label``
    call, 4-connectivity, before its area filter; tests/python/train/test_detector.py checks
    that both agree). Crops need the pixels of every instance, not only its box."""
    labels, count = ndimage.label(map_classes.decode_map(map_rgb) == map_classes.BUILDING)
    if count >= 2 ** 16:
        raise ValueError(f"{count} building components do not fit uint16 labels")
    return labels.astype(np.uint16)


def load_labels(store: TileStore, split: str, config: dict, limit: int | None = None) -> np.ndarray:
    """(T, H, W) uint16 building labels of the store's tiles, memory-mapped from
    cache_dir/buildings_<split>_x<f>[_first<n>]_<decoding sha256[:12]>.npy, decoded on first
    use (~0.5 s per full-resolution tile). The decoding table's hash in the name means a
    changed colour table never reuses stale labels."""
    data = config["data"]
    name = (f"buildings_{split}_x{data['downsample']}" + (f"_first{limit}" if limit else "")
            + f"_{map_classes.decoding_sha256()[:12]}.npy")
    path = cache_dir(config) / name
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        labels = np.stack([building_labels(np.ascontiguousarray(store.rasters[t, 3:].transpose(1, 2, 0)))
                           for t in tqdm(range(len(store)), desc=f"building labels {split}",
                                         mininterval=5)])
        with atomic_path(path) as tmp:
            np.save(tmp, labels)
    labels = np.load(path, mmap_mode="r")
    if labels.shape != (len(store),) + store.rasters.shape[2:]:
        raise RuntimeError(f"{path} holds labels of shape {labels.shape}, the tiles are "
                           f"{(len(store),) + store.rasters.shape[2:]}; delete the stale cache")
    return labels


@dataclass
class InstanceTable:
    """Per label (index = label, row 0 unused): area in pixels and centroid (col, row) in
    pixel-corner coordinates (mean of the pixel centres, as map_classes.Instance)."""

    area_px: np.ndarray
    centroid: np.ndarray

    @classmethod
    def of(cls, labels: np.ndarray) -> "InstanceTable":
        flat = np.asarray(labels).ravel().astype(np.int64)
        count = int(flat.max()) + 1 if flat.size else 1
        area = np.bincount(flat, minlength=count)
        rows, cols = np.divmod(np.arange(flat.size), labels.shape[1])
        with np.errstate(invalid="ignore", divide="ignore"):
            cx = np.bincount(flat, cols + 0.5, count) / area
            cy = np.bincount(flat, rows + 0.5, count) / area
        return cls(area, np.stack([cx, cy], 1))


def world_to_view(x, y, pose_x, pose_y, yaw, footprint, out_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-corner coordinates (u, v) in a view rendered by geometry.render_views of the map
    points (x, y): the inverse of geometry.view_affines (a view pixel at normalised (xn, yn)
    sees body point (−yn·h, −xn·h), i.e. world point p + R(yaw)·body, h = footprint / 2)."""
    dx, dy = np.asarray(x) - pose_x, np.asarray(y) - pose_y
    cos, sin = math.cos(yaw), math.sin(yaw)
    body_x, body_y = cos * dx + sin * dy, -sin * dx + cos * dy
    half = footprint / 2
    return (1 - body_y / half) * out_px / 2, (1 - body_x / half) * out_px / 2


def render_labels(labels: np.ndarray, transform: GeoTransform, poses: "Poses", out_px: int) -> np.ndarray:
    """(N, out_px, out_px) int64 labels seen by the views ``poses`` (all on one tile), nearest
    neighbour through the same affine maps as the aerial views (geometry.view_affines)."""
    theta = view_affines(labels.shape, transform, poses.x, poses.y, poses.yaw, poses.footprint)
    grid = F.affine_grid(theta.float(), [len(poses), 1, out_px, out_px], align_corners=False)
    # float32 holds every uint16 label exactly
    source = torch.from_numpy(np.asarray(labels, dtype=np.float32))[None, None].expand(len(poses), -1, -1, -1)
    sampled = F.grid_sample(source, grid, mode="nearest", padding_mode="zeros", align_corners=False)
    return sampled[:, 0].round().long().numpy()


def crop_objects(crop_labels: np.ndarray, table: InstanceTable, centroid_uv: np.ndarray,
                 min_area_px: float, max_area_px: float) -> tuple[np.ndarray, np.ndarray]:
    """(objects, ignored): (M, 4) x0, y0, x1, y1 boxes (pixel-corner coordinates of the visible
    pixels) of the instances seen by one crop. An object is an instance of min–max area
    (in tile pixels) whose centroid (``centroid_uv[label]``, view coordinates) lies in the
    crop: what the map side counts in a footprint. Ignored: the other visible instances of at
    least the minimum area, i.e. ones cut by the crop edge with the centroid outside, and
    components larger than the maximum (merged blocks, docs/detection.md). Smaller
    components (decoding specks) are background."""
    size = crop_labels.shape[0]
    flat = crop_labels.ravel()
    pixels = np.flatnonzero(flat)
    if not len(pixels):
        return np.zeros((0, 4)), np.zeros((0, 4))
    ids, inverse = np.unique(flat[pixels], return_inverse=True)
    rows, cols = np.divmod(pixels, size)
    x0, y0 = np.full(len(ids), size), np.full(len(ids), size)
    x1, y1 = np.zeros(len(ids), np.int64), np.zeros(len(ids), np.int64)
    np.minimum.at(x0, inverse, cols)
    np.minimum.at(y0, inverse, rows)
    np.maximum.at(x1, inverse, cols + 1)
    np.maximum.at(y1, inverse, rows + 1)
    boxes = np.stack([x0, y0, x1, y1], 1).astype(np.float64)
    area = table.area_px[ids]
    u, v = centroid_uv[ids, 0], centroid_uv[ids, 1]
    inside = (u >= 0) & (u < size) & (v >= 0) & (v < size)
    counted = (area >= min_area_px) & (area <= max_area_px)
    objects = counted & inside
    ignored = (area >= min_area_px) & ~objects
    return boxes[objects], boxes[ignored]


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


# --- export ---------------------------------------------------------------------------------

ONNX_NAME, CARD_NAME = "detector.onnx", "detector.yaml"
OUTPUTS = ("heatmap", "box")


def metadata(config: dict, version: str, threshold: float) -> dict[str, str]:
    """The contract of docs/model_format.md ("Object detector"), plus the object definition
    the labels used, so the map side can count the same objects."""
    data, model, det = config["data"], config["model"], config["detector"]
    return {**dense_model_metadata("detector", data["input_px"], data["footprint_m"] / data["input_px"],
                                   model["mean"], model["std"], STRIDE, version),
            "aerloc.object_classes": ",".join(OBJECT_CLASSES),
            "aerloc.detection_threshold": f"{threshold:g}",
            "aerloc.object_min_area_m2": f"{det['min_area_m2']:g}",
            "aerloc.object_max_area_m2": f"{det['max_area_m2']:g}"}


def onnx_predict(path: Path):
    """``images → (heatmap, box)`` through onnxruntime."""
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = torch.get_num_threads()  # the caller's thread budget
    session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    return lambda images: session.run(list(OUTPUTS), {"image": np.asarray(images, np.float32)})


def torch_predict(model: Detector):
    def predict(images):
        with torch.no_grad():
            return [v.numpy() for v in model(torch.as_tensor(images))]
    return predict


def export_detector(model: Detector, config: dict, out_dir: Path, views: torch.Tensor,
                    threshold: dict, tolerance: float = 1e-4,
                    trained_steps: int | None = None) -> dict:
    """Write ``detector.onnx`` (input ``image``, outputs ``heatmap`` and ``box``) and its card
    ``detector.yaml`` into ``out_dir``. ``threshold``: the chosen row of :func:`evaluate` (on
    the tune tiles). The ONNX file takes its final name only once torch and onnxruntime agree
    on ``views`` within ``tolerance`` for both outputs."""
    out_dir.mkdir(parents=True, exist_ok=True)
    model = model.eval()
    version = weights_version(model)
    target = out_dir / ONNX_NAME
    with atomic_path(target) as tmp:
        export_branch(model, "image", config["data"]["input_px"], tmp,
                      metadata(config, version, threshold["threshold"]), OUTPUTS)
        expected = torch_predict(model)(views)
        got = onnx_predict(tmp)(views.numpy())
        errors = {name: float(np.abs(g - e).max()) for name, g, e in zip(OUTPUTS, got, expected)}
        for name, error in errors.items():
            if not error <= tolerance:
                raise ExportError(f"{name}: torch vs onnxruntime max abs diff {error:.3g} > "
                                  f"{tolerance:g}")
    card = {
        "kind": "detector",
        "file": ONNX_NAME,
        "input": "image",
        "outputs": list(OUTPUTS),
        "object_classes": list(OBJECT_CLASSES),
        "input_px": config["data"]["input_px"],
        "footprint_m": config["data"]["footprint_m"],
        "metres_per_pixel": config["data"]["footprint_m"] / config["data"]["input_px"],
        "output_stride_px": STRIDE,
        "detection_threshold": threshold["threshold"],
        "threshold_choice": {"on": f"last {config['detector']['tune_tiles']} train tiles "
                                   "(never trained on)", **threshold},
        "parameters": sum(p.numel() for p in model.parameters()),
        "trained_steps": trained_steps,
        "model_version": version,
        "sha256": sha256(target),
        "parity_max_abs_diff": errors,
        "decoding_sha256": map_classes.decoding_sha256(),
        "training_config": config,
    }
    with atomic_path(out_dir / CARD_NAME) as tmp:
        tmp.write_text(yaml.safe_dump(card, sort_keys=False))
    return card


def choose_threshold(predict, config: dict, crops: int, seed: int) -> dict:
    """The best-F1 row of :func:`evaluate` on the tune tiles (the last train tiles)."""
    store = BuildingStore(config, "train", config["train"]["train_tiles"])
    tune = np.arange(len(store) - config["detector"]["tune_tiles"], len(store))
    return best_threshold(evaluate(predict, store, config, crops, seed, tune))


def export_run(run_dir: Path, out_dir: Path, tolerance: float = 1e-4, tune_crops: int = 1000,
               parity_crops: int = 32, seed: int = 1) -> dict:
    """train.export for a detector run: threshold on the tune tiles, then export."""
    config, model, steps = load_run(run_dir, TASK.name)
    threshold = choose_threshold(torch_predict(model), config, tune_crops, seed)
    store = BuildingStore(config, "val", config["train"]["val_tiles"])
    poses = evaluation_poses(store.tiles, parity_crops, config["data"]["footprint_m"], seed)
    views, _ = render_poses(store.tiles, poses, config["data"]["input_px"])
    return export_detector(model, config, out_dir, views, threshold, tolerance, steps)


def evaluate_models(models_dir: Path, split: str, crops: int, seed: int,
                    tiles: int | None = None) -> dict:
    """Precision/recall/F1 at IoU 0.5 and count errors of ``models_dir/detector.onnx``
    (onnxruntime) on ``crops`` random crops of ``split``, at the exported threshold
    (``summary``) and at every threshold of :data:`THRESHOLDS` (``by_threshold``)."""

    card_path, onnx_path = models_dir / CARD_NAME, models_dir / ONNX_NAME
    for path in (card_path, onnx_path):
        if not path.is_file():
            raise ExportError(f"{path} is missing")
    config = merge(DEFAULTS, yaml.safe_load(card_path.read_text())["training_config"])
    threshold = float(read_metadata(onnx_path)["aerloc.detection_threshold"])
    store = BuildingStore(config, split, tiles)
    thresholds = np.union1d(THRESHOLDS, [threshold])
    # IoU 0.3 as a diagnostic: a box a few pixels off on a 10 m house still counts there
    # (localisation errors vs missed or invented buildings).
    result = evaluate(onnx_predict(onnx_path), store, config, crops, seed, thresholds=thresholds,
                      ious=(0.5, 0.3))
    by_iou = result.pop("by_iou")
    summary = {f"iou_{iou:g}": next(row for row in rows if row["threshold"] == threshold)
               for iou, rows in by_iou.items()}
    return {"split": split, "model": str(onnx_path), "sha256": sha256(onnx_path),
            **{k: v for k, v in result.items() if k != "by_threshold"},
            "summary": summary["iou_0.5"], "summary_iou_0.3": summary["iou_0.3"],
            "by_threshold": result["by_threshold"]}


# --- label statistics (docs/detection.md) ---------------------------------------------------

def label_statistics(config: dict, split: str) -> dict:
    """How far the map's building components are from single buildings: their size
    distribution, and how much of the building area lies in components above the object size
    limit (merged blocks, campuses), over every tile of ``split``."""
    store = BuildingStore(config, split)
    area_m2 = store.tiles.gsd ** 2
    areas, per_tile, merged_share = [], [], []
    for tile in range(len(store)):
        area = store.table(tile).area_px[1:] * area_m2
        area = area[area >= config["detector"]["min_area_m2"]]
        areas.append(area)
        per_tile.append(len(area))
        merged_share.append(area[area > config["detector"]["max_area_m2"]].sum() / max(area.sum(), 1))
        del store._tables[tile]  # one tile's table at a time
    areas, merged_share = np.concatenate(areas), np.array(merged_share)
    limit = config["detector"]["max_area_m2"]
    return {
        "split": split, "tiles": len(store), "components": int(len(areas)),
        "components_per_tile": float(np.mean(per_tile)),
        "area_m2_percentiles": {str(p): float(np.percentile(areas, p)) for p in (10, 25, 50, 75, 90, 99)},
        "share_of_components_above": {str(c): float(np.mean(areas > c)) for c in (1000, limit, 5000)},
        "share_of_building_area_above": {str(c): float(areas[areas > c].sum() / areas.sum())
                                         for c in (1000, limit, 5000)},
        "tiles_with_over_half_the_building_area_above_limit": float(np.mean(merged_share > 0.5)),
    }


def label_figure(config: dict, tiles: list[str], path: Path) -> None:
    """Per tile (``split/index``): map | components (objects coloured, components above the
    size limit grey) | aerial, at half resolution, written as a PNG."""
    from PIL import Image

    from ..embedding.data import decode_tile

    rng = np.random.default_rng(0)
    rows = []
    for name in tiles:
        split, index = name.split("/")
        tile = decode_tile(data_root(config) / split / f"{index}.jpg", config["data"]["downsample"])
        labels = building_labels(np.ascontiguousarray(tile[3:].transpose(1, 2, 0)))
        area = np.bincount(labels.ravel()) * (config["data"]["tile_gsd_m"] * config["data"]["downsample"]) ** 2
        palette = rng.integers(70, 256, (len(area), 3)).astype(np.uint8)
        palette[area > config["detector"]["max_area_m2"]] = 110
        palette[area < config["detector"]["min_area_m2"]] = 0
        palette[0] = 0
        rows.append(np.concatenate([tile[3:].transpose(1, 2, 0), palette[labels],
                                    tile[:3].transpose(1, 2, 0)], axis=1))
    image = Image.fromarray(np.concatenate(rows)).reduce(2)
    with atomic_path(path) as tmp:
        image.quantize(64).save(tmp, optimize=True)


@torch.no_grad()
def peaks_on_components(predict, store: BuildingStore, config: dict, crops: int, seed: int,
                        threshold: float, chunk: int = 100) -> dict:
    """Do the aerial images show one building per map component? For random crops, the
    detector's peaks (≥ ``threshold``) whose centre pixel lies on a counted object, on a
    component above the size limit (a merged block) or off buildings, per 1000 m² of each
    kind of ground, next to the map's own density of objects. A detector trained on single
    buildings that fires as densely on merged blocks as on single buildings sees several roofs
    where the map has one component."""
    found = detect_crops(predict, store, config, crops, seed, None, threshold, chunk)
    poses, input_px = found["poses"], config["data"]["input_px"]
    pixel_m2 = (config["data"]["footprint_m"] / input_px) ** 2
    names = ("other", "object", "merged")
    peaks, area = dict.fromkeys(names, 0), dict.fromkeys(names, 0.0)
    merged_components = 0
    for tile in np.unique(poses.tile):
        rows = np.flatnonzero(poses.tile == tile)
        size = store.table(int(tile)).area_px
        crop_labels = render_labels(store.labels[tile], store.tiles.transform(int(tile)),
                                    poses[rows], input_px)
        for labels, row in zip(crop_labels, rows):
            kind = np.where(labels == 0, 0, np.where(size[labels] > store.max_area_px, 2,
                                                     (size[labels] >= store.min_area_px).astype(int)))
            for k, name in enumerate(names):
                area[name] += int((kind == k).sum()) * pixel_m2
            merged_components += len(np.unique(labels[kind == 2]))
            centres = found["detections"][row][:, 1:5].reshape(-1, 2, 2).mean(1)
            cols, rws = (np.clip(centres[:, i].astype(int), 0, input_px - 1) for i in (0, 1))
            for k in kind[rws, cols]:
                peaks[names[k]] += 1
    objects = sum(len(o) for o in found["objects"])
    per_1000 = {name: 1000 * peaks[name] / area[name] if area[name] else 0.0 for name in peaks}
    return {"crops": crops, "seed": seed, "threshold": threshold, "peaks": peaks,
            "area_m2": area, "peaks_per_1000_m2": per_1000,
            "map_objects_per_1000_m2_of_object_ground": 1000 * objects / area["object"]
            if area["object"] else 0.0,
            "merged_components_seen": merged_components}


def main(argv: list[str] | None = None) -> None:
    import argparse
    import json

    from ..training.task import load_task_config

    parser = argparse.ArgumentParser(description="statistics of the map-derived building labels "
                                                 "(docs/detection.md)")
    parser.add_argument("--config", type=Path, default=CONFIG_DIR / "detector.yaml")
    parser.add_argument("--figure", type=Path, help="PNG: map | components | aerial")
    parser.add_argument("--figure-tiles", nargs="*", default=["train/1", "train/637", "train/349"])
    parser.add_argument("--json", type=Path, help="write the statistics here")
    parser.add_argument("--models", type=Path, help="also: where detector.onnx fires on val "
                                                    "crops (objects, merged blocks, elsewhere)")
    parser.add_argument("--crops", type=int, default=500)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    config = load_task_config(args.config)
    result = {split: label_statistics(config, split) for split in ("train", "val")}
    if args.models:
    
        path = args.models / ONNX_NAME
        if not path.is_file():
            raise SystemExit(f"detector: error: {path} is missing")
        threshold = float(read_metadata(path)["aerloc.detection_threshold"])
        result["val_peaks"] = peaks_on_components(onnx_predict(path), BuildingStore(config, "val"),
                                                  config, args.crops, 2026, threshold)
    print(json.dumps(result, indent=1))
    if args.json:
        write_text(args.json, json.dumps(result, indent=1) + "\n")
    if args.figure:
        label_figure(config, args.figure_tiles, args.figure)
        print(f"figure → {args.figure}")
