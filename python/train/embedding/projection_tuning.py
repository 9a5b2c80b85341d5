"""Retrain the two projections of an exported embedding, and optionally each trunk's last
residual blocks, on banked features of the frozen rest (issue 13).

Each branch is a ResNet trunk followed by one Linear projection onto the 16-D sphere. The trunks
cost nearly all of a training step, and on a 2-core CPU whose convolutions run at ~130 GFLOP/s a
step of v9's recipe (four map passes per crop) takes 10 s: the 1500–2200 steps a rotation-aware
model needs are 4–6 hours. Here the front of each trunk stays as the export has it, and what
changes is the projection, where the quarter-turn structure of the map descriptor lives
(train.embedding.quarter_turn: f(x) = ¼ Σₖ D⁻ᵏ W t(Rᵏ x)), and the last
``projection_tuning.trainable_blocks`` layers of the trunk (0: the projections alone).

1. A **feature bank**: ``bank_batches`` batches of the training sampler (the config's
   locations, views, rotation and shift negatives and augmentation), each described once by the
   frozen fronts (eval mode): the image views' features, and every map crop's features t(Rᵏ x) at
   its four quarter turns. float16: about 12 MB per batch at 96 px where the whole trunk is
   frozen, 26 MB where the last block trains.
2. **Steps on the bank**: per step one banked batch through the trained layers and the
   config's loss (eq. 1, the rotation and shift negatives, the three other quarter turns of
   every map, and the own-turn family at ``loss.turn_weight``), Adam on those layers only, in
   evaluation mode (BatchNorm keeps the export's statistics). A step costs a fraction of a
   second to about a second, so the trained layers see each banked batch many times.
   A quarter-turn map branch derives its descriptor from all four turns; a plain one describes
   t(x) and takes W t(Rᵏ x), k = 1..3, as the turned maps (EmbeddingModel.loss).

The run directory is train.train's (config.yaml, checkpoint.pt, log.csv, curves.png), so that
``python -m train.export --run DIR`` exports it and the validator is the trainer's.

    python -m train.tune_projection --config train/configs/v15.yaml --out ../runs/v15
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm import tqdm

from ..core.config import REPO_ROOT
from ..training.trainer import (CHECKPOINT_NAME, LOG_FIELDS, LOG_NAME, PLOT_NAME, Trainer,
                                atomic_save, initialise_from, learning_rate_factor, plot_curves,
                                prepare_run_dir, read_log, run_config, run_parser,
                                write_log)
from .model import EmbeddingBranch, EmbeddingModel
from .quarter_turn import turn_crops
from .task import TASK

BANK_NAME = "feature_bank.pt"


def split_trunk(branch: EmbeddingBranch, trainable_blocks: int) -> tuple[nn.Module, nn.Module]:
    """The trunk's frozen front, whose output the bank keeps, and its last ``trainable_blocks``
    layers, trained with the projection (none: nn.Identity)."""
    if branch.pooling != "flatten":
        raise ValueError("projection tuning needs flatten pooling (the projection sees the layout)")
    if trainable_blocks == 0:
        return branch.features, nn.Identity()
    layers = getattr(branch.features, "layers", None)
    if layers is None or not 0 < trainable_blocks < len(layers):
        raise ValueError(f"projection_tuning.trainable_blocks {trainable_blocks}: the trunk must be "
                         "a ResNet with more layers than that")
    return layers[:-trainable_blocks], layers[-trainable_blocks:]


@torch.no_grad()
def trunk_features(branch: EmbeddingBranch, rgb: torch.Tensor, trainable_blocks: int = 0,
                   chunk: int = 128) -> torch.Tensor:
    """(N, C, H, W) features of raw RGB views where the frozen front of the trunk ends, float16."""
    front, _ = split_trunk(branch, trainable_blocks)
    return torch.cat([front((rgb[i:i + chunk] - branch.mean) / branch.std).half()
                      for i in range(0, len(rgb), chunk)])


@torch.no_grad()
def map_trunk_features(branch: EmbeddingBranch, rgb: torch.Tensor, trainable_blocks: int = 0) -> torch.Tensor:
    """(4, N, C, H, W): the features of each crop at its four quarter turns, t(Rᵏ x)."""
    return torch.stack([trunk_features(branch, turn_crops(rgb, k), trainable_blocks) for k in range(4)])


def project(branch: EmbeddingBranch, features: torch.Tensor, trainable_blocks: int = 0) -> torch.Tensor:
    """The branch's descriptors from banked features (EmbeddingBranch.forward from where the
    frozen front ends): (N, C, H, W) → (N, D); a quarter-turn branch's (4, N, C, H, W), the crops'
    four turns → (N, D); a plain branch's (4, N, C, H, W) → (4, N, D), each turn described."""
    _, back = split_trunk(branch, trainable_blocks)
    lead = features.shape[:-3]
    x = back(features.float().flatten(0, len(lead) - 1))
    h = branch.projection(x.flatten(1)).unflatten(0, lead)
    if branch.quarter_turns is not None and h.dim() == 3:
        h = branch.quarter_turns.project(h)
    return F.normalize(h, dim=-1) * branch.radius


def build_bank(model: EmbeddingModel, sampler, batches: int, trainable_blocks: int) -> dict:
    """``batches`` sampler batches described by the frozen trunks (module docstring, 1)."""
    model.eval()
    images, maps, location = [], [], None
    for _ in tqdm(range(batches), desc="feature bank", mininterval=5, dynamic_ncols=True):
        batch = sampler.sample()
        images.append(trunk_features(model.image, batch["images"], trainable_blocks))
        maps.append(map_trunk_features(model.map, batch["maps"], trainable_blocks))
        location = batch["location"]
    return {"images": torch.stack(images), "maps": torch.stack(maps), "location": location,
            "trainable_blocks": trainable_blocks}


def load_or_build_bank(path: Path, model: EmbeddingModel, sampler, batches: int,
                       trainable_blocks: int) -> dict:
    """The run's bank, built once and kept (written atomically) so that a resumed run steps on
    the same features."""
    if path.is_file():
        bank = torch.load(path, map_location="cpu", weights_only=False)
        held = (len(bank["images"]), bank.get("trainable_blocks"))
        if held == (batches, trainable_blocks):
            return bank
        print(f"tune_projection: {path} holds {held[0]} batches cut before {held[1]} trained "
              f"blocks, the config asks {batches} and {trainable_blocks}: rebuilding", file=sys.stderr)
    bank = build_bank(model, sampler, batches, trainable_blocks)
    atomic_save(bank, path)
    return bank


def tune(config: dict, out: Path) -> dict:
    """Tune (or resume) the run in ``out``; returns the last log row."""
    tcfg, pcfg = config["train"], config["projection_tuning"]
    blocks = int(pcfg["trainable_blocks"])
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
    if blocks < 0:
        raise SystemExit(f"tune_projection: error: projection_tuning.trainable_blocks must be ≥ 0, "
                         f"got {blocks}")
    torch.set_num_threads(tcfg["threads"])
    out.mkdir(parents=True, exist_ok=True)
    prepare_run_dir(config, out)
    torch.manual_seed(config["seed"])
    validate = TASK.validator(config)
    trainer = Trainer(config, TASK.train_data(config))
    model = trainer.model
    checkpoint_path, log_path = out / CHECKPOINT_NAME, out / LOG_NAME
    trained = [p for branch in (model.image, model.map)
               for part in (split_trunk(branch, blocks)[1], branch.projection) for p in part.parameters()]
    optimizer = torch.optim.Adam(trained, lr=tcfg["lr"], weight_decay=tcfg["weight_decay"])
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
    bank = load_or_build_bank(out / BANK_NAME, model, trainer.sampler, pcfg["bank_batches"], blocks)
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
        output = {"image": project(model.image, bank["images"][index], blocks)}
        maps = project(model.map, bank["maps"][index], blocks)
        if maps.dim() == 3:  # a plain map branch: each turn described
            output["turned_map"] = maps[1:]
            maps = maps[0]
        output["map"] = maps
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
    args = run_parser(__doc__.split("\n\n")[0]).parse_args(argv)
    tune(run_config(args, "tune_projection"), args.out)
