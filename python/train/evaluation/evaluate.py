"""Retrieval evaluation of the embedding.

    python -m train.evaluate recall --run ../runs/skeleton      (torch checkpoint)
    python -m train.evaluate recall --models ../models          (exported ONNX, onnxruntime)
    python -m train.evaluate recall --models ../models --rotated  (+ rotated-pair recall)
    python -m train.evaluate orientation --models ../models
    python -m train.evaluate position --models ../models
    python -m train.evaluate flights --config python/train/configs/eval/paper.yaml --out out/eval/paper
    python -m train.evaluate failure-prior --out docs/results/odometry/failure_prior
    python -m train.evaluate terrain --models ../models --out ../models/terrain_val.json
    python -m train.evaluate detector --models ../models        (building detector, val crops)

recall: draws N random unaugmented (aerial, map) pairs from val tiles (random tile, position and
yaw, nominal footprint), embeds both and, for each image descriptor, ranks its true map
descriptor among all N map descriptors (paper 1, Fig. 4). Writes recall_<split>.json and
recall_<split>.png: the share of queries whose match is within the top k% of the database, for
k up to 20%.

orientation: the descriptor grid stores each place at 8 orientations, so the map branch must
tell them apart. For N random places, the image at yaw θ is compared with the map of the same
place at θ + k·45°, k = 0…7. Writes orientation_<split>.json: how often k = 0 is the nearest,
how often the nearest is within ±45°, the same split by whether the image retrieves its place
(its true map in the top 1% at k = 0: an image that matches nothing picks a random orientation
too), the mean descriptor distance per offset, and two
rotated-pair recalls (also written by ``recall --rotated`` under "rotated", on the recall's own
pairs):
  top1_percent_recall_by_offset_deg[k·45°]: top-1% recall when every map crop is rotated by k·45°
    relative to its image (database: the N maps at θ_j + k·45°). k = 0 is the plain recall; for
    k ≠ 0 a model that tells orientations apart should fall to chance (1%): a high value means
    it takes a turned map for a match.
  top1_percent_recall_all_orientations: the grid's situation. Database: all N places × 8
    orientations (8N map descriptors); query: the image; match: its own place at its own
    orientation, so the same place turned by 45°…315° competes with it. Recall within the top
    1% of the 8N database.

position: for N random places, the image is compared with the map of the same place at the same
yaw moved by 10, 20, 30, 45, 60, 80 and 100 m. Writes position_<split>.json: the mean descriptor
distance per offset and how often the moved map is nearer than the true one. A tracking filter
needs both to say "not here" well within the particle cloud's spread.

detector: the building detector (train.detector, docs/detection.md) on random unaugmented crops
of val tiles (random tile, position, yaw; nominal footprint): precision, recall and F1 at IoU 0.5
and the mean absolute error of the count of heatmap peaks per crop, at the threshold stored in
detector.onnx and at a sweep of thresholds. Writes detector_<split>.json.

terrain: the terrain classifier (models/terrain.onnx, onnxruntime): overall and per-class patch
accuracy and the confusion matrix on seeded random 28×28 val patches, and the dense accuracy of
whole 128 px crops against the decoded map (train.terrain.export.evaluate_models; docs/terrain.md).

flights: the paper's localisation experiment, simulated flights over the evaluation areas run
through aerloc_node offline (train.flights; docs/evaluation.md).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import onnxruntime
import torch
import yaml

from ..core.atomic import atomic_path, write_text
from ..core.config import DEFAULTS, merge
from ..detection import export as detection_export
from ..embedding.data import Poses, TileStore, evaluation_poses, render_poses
from ..embedding.export import BRANCHES, MODEL_YAML
from ..embedding.model import in_top_fraction, recall_at_fraction, true_match_ranks
from ..sim import appearance
from ..terrain import export as terrain_export
from ..training.onnx_io import ExportError, load_run
from . import comparison, failure_prior, lock_curves
from .flights import command as flights_command
from .position import evaluate_position, position_summary

PERCENTS = np.round(np.concatenate([np.arange(0.1, 1.0, 0.1), np.arange(1, 20.5, 0.5)]), 2)


def recall_curve(ranks: torch.Tensor, percents=PERCENTS) -> dict[float, float]:
    """{k: recall within the top k% of the database}."""
    return {float(k): recall_at_fraction(ranks, k / 100) for k in percents}


class TorchEncoder:
    def __init__(self, run_dir: Path):
        self.config, self.model, _ = load_run(run_dir)

    def __call__(self, branch: str, views: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return getattr(self.model, branch)(views)


class OnnxEncoder:
    def __init__(self, models_dir: Path):
        card_path = models_dir / MODEL_YAML
        if not card_path.is_file():
            raise ExportError(f"{card_path} is missing")
        card = yaml.safe_load(card_path.read_text())
        self.config = merge(DEFAULTS, card["training_config"])
        self.sessions = {}
        for branch in BRANCHES:
            path = models_dir / card["onnx"][branch]["file"]
            if not path.is_file():
                raise ExportError(f"{path} is missing")
            self.sessions[branch] = onnxruntime.InferenceSession(
                str(path), providers=["CPUExecutionProvider"])

    def __call__(self, branch: str, views: torch.Tensor, batch: int = 256) -> torch.Tensor:
        # In batches: onnxruntime holds every activation of a call at once (a map branch that
        # turns with the map runs four passes per crop), and 2000 crops in one call took 22 GB.
        return torch.cat([torch.from_numpy(self.sessions[branch].run(
            ["descriptor"], {branch: views[start:start + batch].numpy()})[0])
            for start in range(0, len(views), batch)])


def appearance_store(store: TileStore, variant: str) -> TileStore:
    """``store`` with every tile's aerial half under the appearance ``variant``
    (train.appearance), applied at the store's resolution; blur σ is given in 0.9 m mosaic
    pixels there, so it is rescaled to the same metres here."""
    operations = [dict(op, sigma_px=op["sigma_px"] * 0.9 / store.gsd) if op["op"] == "blur" else op
                  for op in appearance.resolve(variant)]
    rasters = np.array(store.rasters)
    for tile in range(len(rasters)):
        aerial = np.ascontiguousarray(rasters[tile, :3].transpose(1, 2, 0))
        rasters[tile, :3] = appearance.apply_variant(aerial, operations, store.gsd).transpose(2, 0, 1)
    return TileStore(rasters, store.gsd)


def evaluate_recall(encoder, config: dict, pairs: int, split: str, seed: int,
                    chunk: int = 500, tiles: int | None = None, variant: str = "none") -> dict:
    """Recall of ``encoder(branch, views) → descriptors`` on ``pairs`` random pairs from the
    first ``tiles`` tiles (default all) of ``split``, the aerial views under the appearance
    ``variant`` (the maps never change)."""
    store = TileStore.from_config(config, split, tiles)
    if variant != "none":
        store = appearance_store(store, variant)
    poses = evaluation_poses(store, pairs, config["data"]["footprint_m"], seed)
    descriptors = {"image": [], "map": []}
    for start in range(0, pairs, chunk):
        images, maps = render_poses(store, poses[start:start + chunk], config["data"]["input_px"])
        descriptors["image"].append(encoder("image", images))
        descriptors["map"].append(encoder("map", maps))
    ranks = true_match_ranks(torch.cat(descriptors["image"]), torch.cat(descriptors["map"]))
    curve = recall_curve(ranks)
    return {"split": split, "pairs": pairs, "seed": seed, "tiles": len(store), "variant": variant,
            "top1_percent_recall": curve[1.0], "top5_percent_recall": curve[5.0],
            "median_rank": float(ranks.double().median()), "recall_by_percent": curve}


def evaluate_orientation(encoder, config: dict, places: int, split: str, seed: int,
                         orientations: int = 8, tiles: int | None = None) -> dict:
    """Orientation selectivity of ``encoder`` at ``places`` random places of ``split``."""
    store = TileStore.from_config(config, split, tiles)
    poses = evaluation_poses(store, places, config["data"]["footprint_m"], seed)
    input_px = config["data"]["input_px"]
    images, _ = render_poses(store, poses, input_px)
    image_descriptors = encoder("image", images)
    distances, map_descriptors = [], []
    for offset in range(orientations):
        rotated = Poses(poses.tile, poses.x, poses.y, poses.yaw + offset * 2 * math.pi / orientations,
                        poses.footprint)
        _, maps = render_poses(store, rotated, input_px)
        descriptors = encoder("map", maps)
        distances.append(torch.linalg.vector_norm(descriptors - image_descriptors, dim=1))
        map_descriptors.append(descriptors)
    distances = torch.stack(distances, 1)  # places × offsets
    nearest = distances.argmin(1)
    within_one_bin = (nearest <= 1) | (nearest == orientations - 1)
    degrees = [round(360 * k / orientations) for k in range(orientations)]
    ranks_by_offset = [true_match_ranks(image_descriptors, m) for m in map_descriptors]
    # Split by whether the image retrieves its place at all (true map in the top 1% at 0°): an
    # image that matches nothing also picks a random orientation, which no rotation-aware
    # training can fix.
    retrieved = in_top_fraction(ranks_by_offset[0], 0.01)
    right = nearest == 0
    # Rank of each image's true map (place i, offset 0) among all places × orientations.
    database = torch.cat(map_descriptors)  # offset-major: row k·places + i
    all_ranks = database_ranks(image_descriptors, database, torch.arange(places))
    return {"split": split, "places": places, "seed": seed, "orientations": orientations,
            "nearest_is_true_orientation": _share(right),
            "nearest_within_one_bin": float(within_one_bin.double().mean()),
            "retrieved_share": float(retrieved.double().mean()),
            "nearest_is_true_orientation_if_retrieved": _share(right[retrieved]),
            "nearest_is_true_orientation_if_not_retrieved": _share(right[~retrieved]),
            "mean_distance_by_offset_deg": {deg: float(distances[:, k].mean())
                                            for k, deg in enumerate(degrees)},
            "top1_percent_recall_by_offset_deg": {
                deg: recall_at_fraction(ranks_by_offset[k], 0.01) for k, deg in enumerate(degrees)},
            "top1_percent_recall_all_orientations": database_recall(all_ranks, len(database), 0.01),
            "top5_percent_recall_all_orientations": database_recall(all_ranks, len(database), 0.05),
            "median_rank_all_orientations": float(all_ranks.double().median()),
            "database_all_orientations": len(database)}


def _share(flags: torch.Tensor) -> float | None:
    """Mean of boolean ``flags``; None for an empty set (JSON null, not NaN)."""
    return float(flags.double().mean()) if len(flags) else None


def database_ranks(queries: torch.Tensor, database: torch.Tensor, true_rows: torch.Tensor,
                   chunk: int = 1024) -> torch.Tensor:
    """For query i, how many database rows are strictly closer than its true row."""
    queries, database = queries.double(), database.double()
    ranks = []
    for start in range(0, len(queries), chunk):
        dist = torch.cdist(queries[start:start + chunk], database)
        rows = true_rows[start:start + chunk]
        true = dist[torch.arange(len(rows)), rows]
        ranks.append((dist < true[:, None]).sum(dim=1))
    return torch.cat(ranks)


def database_recall(ranks: torch.Tensor, database_size: int, fraction: float) -> float:
    """Share of queries whose true row is among the first ``fraction`` × database_size."""
    return (ranks + 1 <= fraction * database_size).double().mean().item()


def rotated_summary(result: dict) -> str:
    by_offset = " ".join(f"{deg}° {100 * value:.1f}%"
                         for deg, value in result["top1_percent_recall_by_offset_deg"].items())
    return (f"top-1% recall with the map turned by {by_offset}; against all "
            f"{result['orientations']} orientations of every place "
            f"{100 * result['top1_percent_recall_all_orientations']:.1f}%")


def plot_recall(result: dict, path: Path, label: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    percents = np.array(list(result["recall_by_percent"]))
    recall = 100 * np.array(list(result["recall_by_percent"].values()))
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(percents, recall, label=label)
    ax.plot(percents, percents, "k--", lw=0.8, label="chance")
    ax.set(xlabel="top k% of the database", ylabel="recall (%)", ylim=(0, 100), xlim=(0, 20),
           title=f"{result['split']}: {result['pairs']} pairs, "
                 f"top-1% {100 * result['top1_percent_recall']:.1f}%")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def evaluate_detector(args) -> None:
    """``detector`` subcommand: writes <out>/detector_<split>.json (train.detector)."""
    if args.crops < 1:
        raise SystemExit(f"evaluate: error: --crops must be ≥ 1, got {args.crops}")
    torch.set_num_threads(args.threads)
    try:
        result = detection_export.evaluate_models(args.models, args.split, args.crops, args.seed)
    except ExportError as error:
        raise SystemExit(f"evaluate: error: {error}")
    path = (args.out or args.models) / f"detector_{args.split}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, json.dumps(result, indent=1) + "\n")
    row = result["summary"]
    print(f"{args.split} ({args.crops} crops, {result['objects_per_crop']:.1f} buildings per crop): "
          f"threshold {row['threshold']:g}: precision {100 * row['precision']:.1f}%, recall "
          f"{100 * row['recall']:.1f}%, F1 {100 * row['f1']:.1f}% at IoU 0.5; count error "
          f"{row['count_mae']:.2f} per crop (bias {row['count_bias']:+.2f}, correlation "
          f"{row['count_correlation']:.2f}); at IoU 0.3: precision "
          f"{100 * result['summary_iou_0.3']['precision']:.1f}%, recall "
          f"{100 * result['summary_iou_0.3']['recall']:.1f}% → {path}")


def evaluate_terrain(args) -> None:
    """``terrain`` subcommand: writes the JSON of train.terrain.export.evaluate_models to --out."""
    if args.per_tile < 1 or args.crops < 1:
        raise SystemExit("evaluate: error: --per-tile and --crops must be ≥ 1")
    torch.set_num_threads(args.threads)
    try:
        result = terrain_export.evaluate_models(args.models, args.split, args.per_tile, args.crops, args.seed)
    except ExportError as error:
        raise SystemExit(f"evaluate: error: {error}")
    path = args.out or args.models / f"terrain_{args.split}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, json.dumps(result, indent=1) + "\n")
    patches, dense = result["patches"], result["dense"]
    per_class = ", ".join(f"{name} {100 * row['accuracy']:.1f}%"
                          for name, row in patches["per_class"].items() if row["accuracy"] is not None)
    print(f"{args.split}: {patches['count']} patches: accuracy {100 * patches['accuracy']:.2f}% "
          f"(mean per class {100 * patches['mean_class_accuracy']:.1f}%: {per_class}); dense on "
          f"{dense['crops']} crops: {100 * dense['accuracy']:.2f}% (interior "
          f"{100 * dense['interior']['accuracy']:.2f}%); paper (SAT6) 95.71% → {path}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for command, help_text, count in (("recall", "top-k%% recall curve on random val pairs", 5000),
                                      ("orientation", "does the map branch tell 45° rotations apart", 2000),
                                      ("position", "does the embedding tell a place from the same block "
                                                   "10–100 m away", 2000)):
        tool = sub.add_parser(command, help=help_text)
        source = tool.add_mutually_exclusive_group(required=True)
        source.add_argument("--run", type=Path, help="training run directory (torch)")
        source.add_argument("--models", type=Path, help="directory with image/map.onnx, model.yaml")
        tool.add_argument("--pairs", type=int, default=count, help="random pairs (places)")
        tool.add_argument("--split", default="val", choices=["val", "train"])
        tool.add_argument("--seed", type=int, default=2026)
        tool.add_argument("--out", type=Path, help="output directory (default: the source's)")
        if command == "recall":
            tool.add_argument("--variants", nargs="+", default=[], choices=list(appearance.VARIANTS),
                              help="also the recall with the aerial views under these appearance "
                                   f"variants ({', '.join(appearance.VARIANTS)}; JSON key 'variants')")
            tool.add_argument("--rotated", action="store_true",
                              help="also the recall with maps rotated by k·45° and against all "
                                   "8 orientations of every place (JSON key 'rotated')")
    flights_command.add_arguments(sub.add_parser("flights", help="simulated flights through aerloc_node (docs/evaluation.md)"))
    comparison.add_arguments(sub.add_parser("compare", help="measurement kinds × odometries on the same flights "
                                                            "(docs/second_paper.md)"))
    lock_curves.add_arguments(sub.add_parser("lock-curves", help="locked within N steps against N, for "
                                                                  "several flights runs (issue 18)"))
    failure_prior.add_arguments(sub.add_parser("failure-prior", help="dead reckoning over runs of failed "
                                                                     "odometry: which motion prior (issue 14)"))
    detector = sub.add_parser("detector", help="building detector: precision, recall, F1 at IoU "
                                               "0.5 and count error on random crops")
    detector.add_argument("--models", type=Path, required=True,
                          help="directory with detector.onnx, detector.yaml")
    detector.add_argument("--crops", type=int, default=2000, help="random crops")
    detector.add_argument("--split", default="val", choices=["val", "train"])
    detector.add_argument("--seed", type=int, default=2026)
    detector.add_argument("--threads", type=int, default=1, help="torch / onnxruntime threads")
    detector.add_argument("--out", type=Path, help="output directory (default: --models)")
    terrain = sub.add_parser("terrain", help="terrain classifier: per-class and overall patch "
                                             "accuracy, confusion, dense accuracy on whole crops")
    terrain.add_argument("--models", type=Path, required=True,
                         help="directory with terrain.onnx, terrain.yaml")
    terrain.add_argument("--per-tile", type=int, default=20, help="random patches per tile")
    terrain.add_argument("--crops", type=int, default=700, help="whole input crops (dense)")
    terrain.add_argument("--split", default="val", choices=["val", "train"])
    terrain.add_argument("--seed", type=int, default=2026)
    terrain.add_argument("--threads", type=int, default=1, help="torch / onnxruntime threads")
    terrain.add_argument("--out", type=Path, help="JSON file (default: --models/terrain_<split>.json)")
    args = parser.parse_args(argv)
    if args.command == "terrain":
        evaluate_terrain(args)
        return
    if args.command == "flights":
        raise SystemExit(flights_command.run(args))
    if args.command == "compare":
        raise SystemExit(comparison.run(args))
    if args.command == "lock-curves":
        raise SystemExit(lock_curves.run(args))
    if args.command == "failure-prior":
        raise SystemExit(failure_prior.run(args))
    if args.command == "detector":
        evaluate_detector(args)
        return
    torch.set_num_threads(2)
    try:
        encoder = TorchEncoder(args.run) if args.run else OnnxEncoder(args.models)
    except ExportError as error:
        raise SystemExit(f"evaluate: error: {error}")
    out = args.out or args.run or args.models
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{args.command}_{args.split}"
    if args.command == "position":
        result = evaluate_position(encoder, encoder.config, args.pairs, args.split, args.seed)
        summary = position_summary(result)
    elif args.command == "orientation":
        result = evaluate_orientation(encoder, encoder.config, args.pairs, args.split, args.seed)
        summary = (f"nearest orientation correct {100 * result['nearest_is_true_orientation']:.1f}%, "
                   f"within ±45° {100 * result['nearest_within_one_bin']:.1f}%; "
                   + rotated_summary(result))
    else:
        result = evaluate_recall(encoder, encoder.config, args.pairs, args.split, args.seed)
        plot_recall(result, stem.with_suffix(".png"), "run" if args.run else "onnx")
        summary = (f"top-1% recall {100 * result['top1_percent_recall']:.1f}%, "
                   f"top-5% {100 * result['top5_percent_recall']:.1f}%, median rank {result['median_rank']:.0f}")
        if args.variants:
            result["variants"] = {}
            for variant in args.variants:
                row = evaluate_recall(encoder, encoder.config, args.pairs, args.split, args.seed,
                                      variant=variant)
                result["variants"][variant] = {key: row[key] for key in
                                               ("top1_percent_recall", "top5_percent_recall",
                                                "median_rank")}
                summary += (f"\n{variant}: top-1% {100 * row['top1_percent_recall']:.1f}%, "
                            f"top-5% {100 * row['top5_percent_recall']:.1f}%")
        if args.rotated:
            # Same seed and count: the same places as the pairs above (offset 0 = the recall).
            result["rotated"] = evaluate_orientation(encoder, encoder.config, args.pairs,
                                                     args.split, args.seed)
            summary += "\nrotated: " + rotated_summary(result["rotated"])
    result["source"] = str(args.run or args.models)
    write_text(stem.with_suffix(".json"), json.dumps(result, indent=1) + "\n")
    print(f"{args.split} ({args.pairs} {args.command == 'recall' and 'pairs' or 'places'}): {summary}"
          f" → {stem}.json")
