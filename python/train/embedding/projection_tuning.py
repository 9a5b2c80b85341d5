"""Retrain only the two projections of an exported embedding on frozen trunk features (issue 13).

Each branch is a ResNet trunk followed by one Linear projection onto the 16-D sphere. The trunks
cost nearly all of a training step, and on a 2-core CPU whose convolutions run at ~10 GFLOP/s a
step of v9's recipe (four map passes per crop) takes 10 s: the 1500–2200 steps a rotation-aware
model needs are 4–6 hours. Here the trunks stay as the export has them, and what changes is the
projection, where the quarter-turn structure of the map descriptor lives
(train.embedding.quarter_turn: f(x) = ¼ Σₖ D⁻ᵏ W t(Rᵏ x)).

1. A **feature bank**: ``bank_batches`` batches of the training sampler (the config's
   locations, views, rotation and shift negatives and augmentation), each described once by the
   frozen trunks (eval mode): the image views' flattened features s, and every map crop's
   features t(Rᵏ x) at its four quarter turns. float16, about 12 MB per batch at 96 px.
2. **Steps on the bank**: per step one banked batch through the two projections and the
   config's loss (eq. 1, the rotation and shift negatives, the three other quarter turns of
   every map, and the own-turn family at ``loss.turn_weight``), Adam on the projections only.
   A step costs milliseconds, so the projections see each banked batch many times.

The run directory is train.train's (config.yaml, checkpoint.pt, log.csv, curves.png), so that
``python -m train.export --run DIR`` exports it and the validator is the trainer's.

    python -m train.tune_projection --config train/configs/v15.yaml --out ../runs/v15
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from ..core.config import REPO_ROOT
from ..training.task import load_task_config
from ..training.trainer import (CHECKPOINT_NAME, LOG_FIELDS, LOG_NAME, PLOT_NAME, Trainer,
                                atomic_save, initialise_from, learning_rate_factor, plot_curves,
                                prepare_run_dir, read_log, write_log)
from .model import EmbeddingBranch, EmbeddingModel
from .quarter_turn import turn_crops
from .task import TASK

BANK_NAME = "feature_bank.pt"


@torch.no_grad()
def trunk_features(branch: EmbeddingBranch, rgb: torch.Tensor, chunk: int = 128) -> torch.Tensor:
    """(N, F) flattened trunk features of raw RGB views (the projection's input), float16."""
    if branch.pooling != "flatten":
        raise ValueError("projection tuning needs flatten pooling (the projection sees the layout)")
    out = []
    for start in range(0, len(rgb), chunk):
        x = branch.features((rgb[start:start + chunk] - branch.mean) / branch.std)
        out.append(x.flatten(1).half())
    return torch.cat(out)


@torch.no_grad()
def map_trunk_features(branch: EmbeddingBranch, rgb: torch.Tensor) -> torch.Tensor:
    """(4, N, F): the trunk features of each crop at its four quarter turns, t(Rᵏ x)."""
    return torch.stack([trunk_features(branch, turn_crops(rgb, k)) for k in range(4)])


def project(branch: EmbeddingBranch, features: torch.Tensor) -> torch.Tensor:
    """The branch's descriptor from banked features: (N, F) for a plain branch, (4, N, F) for a
    quarter-turn one (EmbeddingBranch.forward after its trunk)."""
    h = branch.projection(features.float())
    if branch.quarter_turns is not None:
        h = branch.quarter_turns.project(h)
    return F.normalize(h, dim=1) * branch.radius


def build_bank(model: EmbeddingModel, sampler, batches: int) -> dict:
    """``batches`` sampler batches described by the frozen trunks (module docstring, 1)."""
    model.eval()
    images, maps, location = [], [], None
    for _ in tqdm(range(batches), desc="feature bank", mininterval=5, dynamic_ncols=True):
        batch = sampler.sample()
        images.append(trunk_features(model.image, batch["images"]))
        maps.append(map_trunk_features(model.map, batch["maps"])
                    if model.map.quarter_turns is not None else trunk_features(model.map, batch["maps"]))
        location = batch["location"]
    return {"images": torch.stack(images), "maps": torch.stack(maps), "location": location}


def load_or_build_bank(path: Path, model: EmbeddingModel, sampler, batches: int) -> dict:
    """The run's bank, built once and kept (written atomically) so that a resumed run steps on
    the same features."""
    if path.is_file():
        bank = torch.load(path, map_location="cpu", weights_only=False)
        if len(bank["images"]) == batches:
            return bank
        print(f"tune_projection: {path} holds {len(bank['images'])} batches, the config asks "
              f"{batches}: rebuilding", file=sys.stderr)
    bank = build_bank(model, sampler, batches)
    atomic_save(bank, path)
    return bank


def tune(config: dict, out: Path) -> dict:
    """Tune (or resume) the run in ``out``; returns the last log row."""
    tcfg, pcfg = config["train"], config["projection_tuning"]
    if not tcfg["init_from"]:
        raise SystemExit("tune_projection: error: train.init_from must name the export (or run) "
                         "whose trunks are kept")
    if int(pcfg["bank_batches"]) < 1:
        raise SystemExit(f"tune_projection: error: projection_tuning.bank_batches must be ≥ 1, "
                         f"got {pcfg['bank_batches']}")
    for branch in ("image", "map"):
        if config["model"][branch]["pooling"] != "flatten":
            raise SystemExit(f"tune_projection: error: model.{branch}.pooling must be flatten (the "
                             "projection must see the feature map's layout)")
    torch.set_num_threads(tcfg["threads"])
    out.mkdir(parents=True, exist_ok=True)
    prepare_run_dir(config, out)
    torch.manual_seed(config["seed"])
    validate = TASK.validator(config)
    trainer = Trainer(config, TASK.train_data(config))
    model = trainer.model
    checkpoint_path, log_path = out / CHECKPOINT_NAME, out / LOG_NAME
    projections = [p for branch in (model.image, model.map) for p in branch.projection.parameters()]
    optimizer = torch.optim.Adam(projections, lr=tcfg["lr"], weight_decay=tcfg["weight_decay"])
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda step: learning_rate_factor(step, tcfg))
    step, elapsed, rows = 0, 0.0, []
    rng = np.random.default_rng(config["seed"])
    if checkpoint_path.is_file():
        state = torch.load(checkpoint_path, map_location="cpu", weights_only=False)
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        rng.bit_generator.state = state["rng"]
        step, elapsed = state["step"], state["elapsed_s"]
        rows = read_log(log_path, step)
        print(f"resuming {out} from step {step}", file=sys.stderr)
    else:
        initialise_from(trainer, config, REPO_ROOT / tcfg["init_from"], quiet=False)
    model.eval()  # the trunks are frozen, BatchNorm included
    bank = load_or_build_bank(out / BANK_NAME, model, trainer.sampler, pcfg["bank_batches"])
    log_fields = LOG_FIELDS + list(TASK.metrics)

    def record(losses: list[float], validate_now: bool) -> None:
        row = {"step": step, "loss": f"{np.mean(losses):.6f}",
               "lr": f"{scheduler.get_last_lr()[0]:.3e}", "samples_per_s": "",
               "elapsed_s": f"{elapsed:.1f}", **{column: "" for column in TASK.metrics}}
        if validate_now:
            scores = validate(model)
            row.update({k: f"{scores[k]:.4f}" for k in TASK.metrics})
            shown = " ".join(f"{label} {scores[k]:.3f}" for k, label in TASK.metrics.items())
            tqdm.write(f"step {step}: loss {row['loss']} val {shown}")
        rows.append(row)
        write_log(log_path, rows, log_fields)

    def batch_loss(index: int) -> torch.Tensor:
        output = {"image": project(model.image, bank["images"][index]),
                  "map": project(model.map, bank["maps"][index])}
        return model.loss(output, bank["location"])

    if step == 0:
        with torch.no_grad():
            record([batch_loss(0).item()], True)
    losses = []
    bar = tqdm(total=tcfg["steps"], initial=step, unit="it", mininterval=5, dynamic_ncols=True)
    while step < tcfg["steps"]:
        start = time.perf_counter()
        loss = batch_loss(int(rng.integers(len(bank["images"]))))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        scheduler.step()
        step += 1
        elapsed += time.perf_counter() - start
        losses.append(loss.item())
        bar.update(1)
        val_now = step % tcfg["val_every"] == 0 or step == tcfg["steps"]
        if step % tcfg["log_every"] == 0 or val_now:
            record(losses, val_now)
            losses = []
        if step % tcfg["checkpoint_every"] == 0 or step == tcfg["steps"]:
            atomic_save({"step": step, "elapsed_s": elapsed, "model": model.state_dict(),
                         "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
                         "rng": rng.bit_generator.state}, checkpoint_path)
            plot_curves(rows, out / PLOT_NAME, TASK)
    bar.close()
    return rows[-1]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, type=Path, help="experiment YAML")
    parser.add_argument("--out", required=True, type=Path, help="run directory")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="config overrides, e.g. train.steps=10")
    args = parser.parse_args(argv)
    if not args.config.is_file():
        raise SystemExit(f"tune_projection: error: config {args.config} not found")
    try:
        config = load_task_config(args.config, args.set)
    except (KeyError, ValueError) as error:
        raise SystemExit(f"tune_projection: error: {args.config}: {error}")
    tune(config, args.out)
