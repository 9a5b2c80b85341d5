"""``python -m train.detector``: statistics of the map-derived building labels (docs/detection.md),
their figure, and where a detector fires on them."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from ..core.atomic import atomic_path, write_text
from ..core.config import CONFIG_DIR, data_root
from ..embedding.data import decode_tile
from ..training.onnx_io import read_metadata
from ..training.task import load_task_config
from .data import BuildingStore
from .export import ONNX_NAME, onnx_predict
from .labels import building_labels, render_labels
from .task import detect_crops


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
