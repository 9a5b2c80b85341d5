"""Train the embedding network (paper §IV.B).

    python -m train.train --config train/configs/skeleton.yaml --out ../runs/skeleton

Rerunning the same command resumes from the run's last checkpoint. The run directory holds
config.yaml, checkpoint.pt (written atomically), log.csv (loss, learning rate, throughput and
periodic val recall) and curves.png.
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from .config import CONFIG_NAME, load_config, save_config
from .data import TileStore, TripletBatchSampler, evaluation_poses, render_poses
from .model import EmbeddingModel, recall_at_fraction, true_match_ranks

CHECKPOINT_NAME = "checkpoint.pt"
LOG_NAME = "log.csv"
PLOT_NAME = "curves.png"
LOG_FIELDS = ["step", "loss", "lr", "samples_per_s", "elapsed_s", "val_top1", "val_top5"]


def bf16_enabled(train_config: dict) -> bool:
    """``bf16: auto`` enables bf16 autocast only where the CPU has AVX-512 (BF16): on an
    AVX2-only CPU autocast emulates bf16 and a step is ~10× slower than fp32."""
    setting = train_config["bf16"]
    if setting == "auto":
        return "AVX512" in torch.backends.cpu.get_cpu_capability()
    return bool(setting)


def learning_rate_factor(step: int, train_config: dict) -> float:
    """Multiplier of the base learning rate at ``step`` (0-based): constant, or linear
    warm-up over ``warmup_steps`` followed by cosine decay to ``min_lr_ratio``."""
    if train_config["schedule"] == "constant":
        return 1.0
    warmup, total = train_config["warmup_steps"], train_config["steps"]
    if step < warmup:
        return (step + 1) / warmup
    progress = min(1.0, (step - warmup) / max(1, total - warmup))
    floor = train_config["min_lr_ratio"]
    return floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * progress))


def to_input(batch: torch.Tensor, channels_last: bool) -> torch.Tensor:
    return batch.contiguous(memory_format=torch.channels_last) if channels_last else batch


@torch.no_grad()
def describe(branch: torch.nn.Module, views: torch.Tensor, chunk: int = 250) -> torch.Tensor:
    return torch.cat([branch(views[i:i + chunk]) for i in range(0, len(views), chunk)])


@torch.no_grad()
def validation_recall(model: EmbeddingModel, images, maps) -> dict:
    was_training = model.training
    model.eval()
    ranks = true_match_ranks(describe(model.image, images), describe(model.map, maps))
    model.train(was_training)
    return {"val_top1": recall_at_fraction(ranks, 0.01), "val_top5": recall_at_fraction(ranks, 0.05)}


def atomic_save(obj, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def read_log(path: Path, up_to_step: int) -> list[dict]:
    if not path.exists():
        return []
    with open(path) as f:
        return [row for row in csv.DictReader(f) if int(row["step"]) <= up_to_step]


def write_log(path: Path, rows: list[dict]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, LOG_FIELDS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)


def plot_curves(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([int(r["step"]) for r in rows])
    loss = np.array([float(r["loss"]) for r in rows])
    val = [(int(r["step"]), float(r["val_top1"]), float(r["val_top5"]))
           for r in rows if r["val_top1"] != ""]
    fig, (ax_loss, ax_val) = plt.subplots(1, 2, figsize=(10, 4))
    ax_loss.plot(steps, loss)
    ax_loss.set(xlabel="step", ylabel="loss (eq. 1)", title="training loss")
    if val:
        vs, v1, v5 = map(np.array, zip(*val))
        ax_val.plot(vs, 100 * v1, "o-", label="top-1%")
        ax_val.plot(vs, 100 * v5, "s-", label="top-5%")
        ax_val.legend()
    ax_val.set(xlabel="step", ylabel="recall (%)", title="val recall", ylim=(0, 100))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def prepare_run_dir(config: dict, out: Path) -> None:
    """A run directory belongs to one config: resuming with another one is refused."""
    saved = out / CONFIG_NAME
    if saved.exists():
        if load_config(saved) != config:
            raise SystemExit(f"train: error: {out} holds a run with a different config; "
                             "pass a new --out")
    else:
        save_config(config, out)


def train(config: dict, out: Path) -> dict:
    """Train (or resume) the run in ``out``; returns the last log row."""
    tcfg = config["train"]
    torch.set_num_threads(tcfg["threads"])
    out.mkdir(parents=True, exist_ok=True)
    prepare_run_dir(config, out)
    torch.manual_seed(config["seed"])

    train_store = TileStore.from_config(config, "train", tcfg["train_tiles"])
    val_store = TileStore.from_config(config, "val", tcfg["val_tiles"])
    val_images, val_maps = render_poses(
        val_store, evaluation_poses(val_store, tcfg["val_pairs"], config["data"]["footprint_m"],
                                    config["seed"]), config["data"]["input_px"])
    sampler = TripletBatchSampler(train_store, config, config["seed"])
    model = EmbeddingModel.build(config)
    channels_last, use_bf16 = tcfg["channels_last"], bf16_enabled(tcfg)
    if channels_last:
        model = model.to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(model.parameters(), lr=tcfg["lr"],
                                 weight_decay=tcfg["weight_decay"])
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda step: learning_rate_factor(step, tcfg))

    checkpoint_path, log_path = out / CHECKPOINT_NAME, out / LOG_NAME
    step, elapsed = 0, 0.0
    if checkpoint_path.exists():
        state = torch.load(checkpoint_path, weights_only=False)
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        sampler.load_state_dict(state["sampler"])
        torch.set_rng_state(state["torch_rng"])
        step, elapsed = state["step"], state["elapsed_s"]
        print(f"resuming {out} from step {step}", file=sys.stderr)
    rows = read_log(log_path, step)

    def save_checkpoint():
        atomic_save({"step": step, "elapsed_s": elapsed, "model": model.state_dict(),
                     "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
                     "sampler": sampler.state_dict(), "torch_rng": torch.get_rng_state()},
                    checkpoint_path)

    samples_per_step = config["data"]["locations"] * config["data"]["views"]
    model.train()
    losses, window_start = [], time.perf_counter()
    bar = tqdm(total=tcfg["steps"], initial=step, unit="it", mininterval=2, dynamic_ncols=True)
    while step < tcfg["steps"]:
        start = time.perf_counter()
        batch = sampler.sample()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=use_bf16):
            output = model(to_input(batch["images"], channels_last),
                           to_input(batch["maps"], channels_last))
        loss = model.loss(output, batch["location"])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        scheduler.step()
        step += 1
        elapsed += time.perf_counter() - start
        losses.append(loss.item())
        bar.update(1)
        bar.set_postfix(loss=f"{losses[-1]:.4f}")

        log_now = step % tcfg["log_every"] == 0 or step == tcfg["steps"]
        val_now = step % tcfg["val_every"] == 0 or step == tcfg["steps"]
        if log_now or val_now:
            now = time.perf_counter()
            row = {"step": step, "loss": f"{np.mean(losses):.6f}",
                   "lr": f"{scheduler.get_last_lr()[0]:.3e}",
                   "samples_per_s": f"{len(losses) * samples_per_step / (now - window_start):.1f}",
                   "elapsed_s": f"{elapsed:.1f}", "val_top1": "", "val_top5": ""}
            if val_now:
                recall = validation_recall(model, val_images, val_maps)
                row.update({k: f"{v:.4f}" for k, v in recall.items()})
                bar.write(f"step {step}: loss {row['loss']} val top-1% {recall['val_top1']:.3f} "
                          f"top-5% {recall['val_top5']:.3f}")
            rows.append(row)
            write_log(log_path, rows)
            losses, window_start = [], time.perf_counter()
            if val_now:
                plot_curves(rows, out / PLOT_NAME)
        if step % tcfg["checkpoint_every"] == 0 or step == tcfg["steps"]:
            save_checkpoint()
    bar.close()
    if rows:
        plot_curves(rows, out / PLOT_NAME)
    return rows[-1] if rows else {}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, type=Path, help="experiment YAML")
    parser.add_argument("--out", required=True, type=Path, help="run directory")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="config overrides, e.g. train.steps=10")
    args = parser.parse_args(argv)
    if not args.config.is_file():
        raise SystemExit(f"train: error: config {args.config} not found")
    train(load_config(args.config, args.set), args.out)


if __name__ == "__main__":
    main()
