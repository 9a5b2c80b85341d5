"""Building labels from the map half of a tile (connected components of its building colour),
rendered into crops as object boxes."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from scipy import ndimage
from tqdm import tqdm

from ..core.atomic import atomic_path
from ..core.config import cache_dir
from ..core.geometry import GeoTransform, view_affines
from ..embedding.data import Poses, TileStore
from ..terrain import classes as map_classes


def building_labels(map_rgb: np.ndarray) -> np.ndarray:
    """H×W uint16 instance labels (0: no building) of an H×W×3 map image: the connected
    components of :func:`train.terrain.classes.building_instances` (the same ``ndimage.label``
    call, 4-connectivity, before its area filter; tests/python/train/detection/test_labels.py checks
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
