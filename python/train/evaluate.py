"""Retrieval evaluation of the embedding.

    python -m train.evaluate recall --run ../runs/skeleton      (torch checkpoint)
    python -m train.evaluate recall --models ../models          (exported ONNX, onnxruntime)

Draws N random unaugmented (aerial, map) pairs from val tiles (random tile, position and yaw,
nominal footprint), embeds both and, for each image descriptor, ranks its true map descriptor
among all N map descriptors. Writes recall_<split>.json and recall_<split>.png: the share of
queries whose match is within the top k% of the database, for k up to 20%.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
import yaml

from .config import DEFAULTS, merge
from .data import TileStore, evaluation_poses, render_poses
from .export import BRANCHES, MODEL_YAML, ExportError, load_run
from .model import recall_at_fraction, true_match_ranks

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
        import onnxruntime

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

    def __call__(self, branch: str, views: torch.Tensor) -> torch.Tensor:
        output = self.sessions[branch].run(["descriptor"], {branch: views.numpy()})[0]
        return torch.from_numpy(output)


def evaluate_recall(encoder, config: dict, pairs: int, split: str, seed: int,
                    chunk: int = 500, tiles: int | None = None) -> dict:
    """Recall of ``encoder(branch, views) → descriptors`` on ``pairs`` random pairs from the
    first ``tiles`` tiles (default all) of ``split``."""
    store = TileStore.from_config(config, split, tiles)
    poses = evaluation_poses(store, pairs, config["data"]["footprint_m"], seed)
    descriptors = {"image": [], "map": []}
    for start in range(0, pairs, chunk):
        images, maps = render_poses(store, poses[start:start + chunk], config["data"]["input_px"])
        descriptors["image"].append(encoder("image", images))
        descriptors["map"].append(encoder("map", maps))
    ranks = true_match_ranks(torch.cat(descriptors["image"]), torch.cat(descriptors["map"]))
    curve = recall_curve(ranks)
    return {"split": split, "pairs": pairs, "seed": seed, "tiles": len(store),
            "top1_percent_recall": curve[1.0], "top5_percent_recall": curve[5.0],
            "median_rank": float(ranks.double().median()), "recall_by_percent": curve}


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
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    recall = sub.add_parser("recall", help="top-k%% recall curve on random val pairs")
    source = recall.add_mutually_exclusive_group(required=True)
    source.add_argument("--run", type=Path, help="training run directory (torch)")
    source.add_argument("--models", type=Path, help="directory with image/map.onnx, model.yaml")
    recall.add_argument("--pairs", type=int, default=5000)
    recall.add_argument("--split", default="val", choices=["val", "train"])
    recall.add_argument("--seed", type=int, default=2026)
    recall.add_argument("--out", type=Path, help="output directory (default: the source's)")
    args = parser.parse_args(argv)
    torch.set_num_threads(2)
    try:
        encoder = TorchEncoder(args.run) if args.run else OnnxEncoder(args.models)
    except ExportError as error:
        raise SystemExit(f"evaluate: error: {error}")
    out = args.out or args.run or args.models
    out.mkdir(parents=True, exist_ok=True)
    result = evaluate_recall(encoder, encoder.config, args.pairs, args.split, args.seed)
    result["source"] = str(args.run or args.models)
    stem = out / f"recall_{args.split}"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    plot_recall(result, stem.with_suffix(".png"), "run" if args.run else "onnx")
    print(f"{args.split} ({args.pairs} pairs): top-1% recall {100 * result['top1_percent_recall']:.1f}%, "
          f"top-5% {100 * result['top5_percent_recall']:.1f}%, median rank {result['median_rank']:.0f}"
          f" → {stem}.json")


if __name__ == "__main__":
    main()
