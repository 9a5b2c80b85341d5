"""Train a network: the embedding (paper §IV.B), the terrain classifier or the detector (issue 7).

    python -m train.train --config train/configs/skeleton.yaml --out ../runs/skeleton
    torchrun --nproc_per_node=4 -m train.train --config train/configs/paper.yaml --out ../runs/paper
    python -m train.train --config train/configs/terrain.yaml --out ../runs/terrain

A config's ``task`` key picks what is trained (:class:`Task`): absent, the embedding; otherwise
the module ``train.<task>`` (:data:`TASK_MODULES`) supplies the task and its config defaults.
Everything else (config handling, resume, progress bar, log.csv, curves, --until-step, torchrun)
is shared by every task.

Rerunning the same command resumes from the run's last checkpoint (``--until-step N`` stops
after step N with a checkpoint, e.g. to fit a job's time limit). The run directory holds
config.yaml, checkpoint.pt (written atomically), log.csv (loss, learning rate, throughput and
periodic val recall) and curves.png.

Under torchrun (its RANK / WORLD_SIZE / LOCAL_RANK environment) every process is one rank of a
DistributedDataParallel job: NCCL on CUDA (rank r uses GPU LOCAL_RANK), gloo on CPU. Each rank
samples its own ``data.locations × data.views`` pairs per step from its own seed (rank 0: the
config's seed, so a 1-process job samples as a plain run), gradients are averaged over the
ranks, so one optimiser step sees ``WORLD_SIZE × locations × views`` pairs (triplets are formed
within each rank's batch; the learning rate is not rescaled). Only rank 0 writes the run
directory and shows the progress bar; logged loss is the mean over ranks and samples_per_s the
total. The checkpoint holds every rank's sampler and RNG state, so a resumed job with the same
WORLD_SIZE continues exactly where it stopped. ``train.threads`` is per process.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import importlib
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
import torch.distributed as dist
import yaml
from tqdm import tqdm

from ..core.atomic import atomic_path
from ..core.config import CONFIG_NAME, DEFAULTS, REPO_ROOT, merge, parse_overrides, save_config
from ..embedding.data import Poses, TileStore, TripletBatchSampler, evaluation_poses, render_poses
from ..embedding.model import EmbeddingModel, recall_at_fraction, true_match_ranks

CHECKPOINT_NAME = "checkpoint.pt"
LOG_NAME = "log.csv"
PLOT_NAME = "curves.png"
LOG_FIELDS = ["step", "loss", "lr", "samples_per_s", "elapsed_s"]  # then the task's metrics


class Task:
    """What the shared training loop needs from one kind of network. A task module
    (:data:`TASK_MODULES`) defines a subclass and an instance ``TASK``.

    ``defaults``: the full config defaults of the task (a YAML config overrides a subset; unknown
    keys are rejected). The loop reads ``seed`` and, from ``train``: steps, lr, schedule,
    warmup_steps, min_lr_ratio, weight_decay, bf16, channels_last, threads, log_every,
    checkpoint_every, val_every. ``metrics``: the validation columns of log.csv → their legend
    in curves.png (fractions, plotted in %)."""

    name: str
    defaults: dict
    metrics: dict[str, str]
    metrics_axis = "%"
    loss_label = "loss"

    def train_data(self, config: dict):
        """The training data the sampler draws from (loaded once per process)."""
        raise NotImplementedError

    def build(self, config: dict) -> torch.nn.Module:
        raise NotImplementedError

    def sampler(self, data, config: dict, seed: int):
        """An object with ``sample() → batch``, ``state_dict()`` and ``load_state_dict()``
        (exact resume)."""
        raise NotImplementedError

    def samples_per_step(self, config: dict) -> int:
        raise NotImplementedError

    def forward(self, net: torch.nn.Module, batch: dict, device: torch.device,
                channels_last: bool):
        """The network's output on ``batch`` (run under autocast when bf16 is on)."""
        raise NotImplementedError

    def loss(self, model: torch.nn.Module, output, batch: dict,
             device: torch.device) -> torch.Tensor:
        raise NotImplementedError

    def validator(self, config: dict) -> Callable[[torch.nn.Module], dict[str, float]]:
        """Prepares the validation data once; the returned function scores the model (eval
        mode is set by the caller) with one value per ``metrics`` column."""
        raise NotImplementedError


@dataclass
class Distributed:
    """Where this process stands in a torchrun job; the defaults are a plain single process."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))
    enabled: bool = False
    owns_group: bool = False

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def barrier(self) -> None:
        if self.enabled:
            dist.barrier()

    def mean(self, value: float) -> float:
        """The mean of ``value`` over the ranks."""
        if not self.enabled:
            return value
        tensor = torch.tensor([value], dtype=torch.float64, device=self.device)
        dist.all_reduce(tensor)
        return tensor.item() / self.world_size

    def gather(self, obj) -> list:
        """[obj of rank 0, obj of rank 1, …] (on every rank)."""
        if not self.enabled:
            return [obj]
        objects = [None] * self.world_size
        dist.all_gather_object(objects, obj)
        return objects

    def close(self) -> None:
        if self.owns_group:
            dist.destroy_process_group()


def distributed_from_env() -> Distributed:
    """A plain process unless torchrun's RANK and WORLD_SIZE are set; then join (or reuse) the
    process group: NCCL with one GPU per rank where CUDA is available, else gloo on CPU."""
    if "RANK" not in os.environ or "WORLD_SIZE" not in os.environ:
        return Distributed()
    rank, world_size = int(os.environ["RANK"]), int(os.environ["WORLD_SIZE"])
    local_rank = int(os.environ.get("LOCAL_RANK", 0))
    if torch.cuda.is_available():
        device, backend = torch.device("cuda", local_rank), "nccl"
        torch.cuda.set_device(device)
    else:
        device, backend = torch.device("cpu"), "gloo"
    owns_group = not dist.is_initialized()
    if owns_group:
        dist.init_process_group(backend)
    return Distributed(rank, world_size, local_rank, device, True, owns_group)


def sampling_seed(seed: int, rank: int) -> int:
    """The sampler seed of ``rank``: the config's seed for rank 0 (a plain run), an independent
    stream (NumPy SeedSequence spawn key) for every other rank."""
    if rank == 0:
        return seed
    return int(np.random.SeedSequence(seed, spawn_key=(rank,)).generate_state(1, np.uint64)[0]
               % 2**63)


def parameter_checksum(model: torch.nn.Module) -> str:
    """SHA-256 (16 hex digits) of every parameter's bytes: equal on every rank of a job that
    stayed in sync, and equal to that of the checkpoint rank 0 saved."""
    digest = hashlib.sha256()
    for name, parameter in model.named_parameters():
        digest.update(name.encode())
        digest.update(parameter.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]


def bf16_enabled(train_config: dict, device: torch.device | None = None) -> bool:
    """``bf16: auto`` enables bf16 autocast only where the CPU has AVX-512 (BF16): on an
    AVX2-only CPU autocast emulates bf16 and a step is ~10× slower than fp32. On CUDA, auto
    means the GPU supports bf16."""
    setting = train_config["bf16"]
    if setting == "auto":
        if device is not None and device.type == "cuda":
            return torch.cuda.is_bf16_supported()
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
    device = next(branch.parameters()).device
    return torch.cat([branch(views[i:i + chunk].to(device)).cpu()
                      for i in range(0, len(views), chunk)])


@torch.no_grad()
def validation_recall(model: EmbeddingModel, images, maps, turned_maps=()) -> dict:
    """Top-1% and top-5% recall of val pairs and, given the same places' maps turned by other
    multiples of 45° (``turned_maps``, one batch per offset), the share of places whose true
    orientation is the nearest (the caller puts the model in eval mode)."""
    image_desc, map_desc = describe(model.image, images), describe(model.map, maps)
    ranks = true_match_ranks(image_desc, map_desc)
    metrics = {"val_top1": recall_at_fraction(ranks, 0.01),
               "val_top5": recall_at_fraction(ranks, 0.05)}
    if len(turned_maps):
        distances = torch.stack([torch.linalg.vector_norm(describe(model.map, m) - image_desc, dim=1)
                                 for m in (maps, *turned_maps)], dim=1)
        metrics["val_orient"] = (distances.argmin(1) == 0).double().mean().item()
    return metrics


class EmbeddingTask(Task):
    """Paper 1 §IV.B: triplet batches of (aerial, map) views, loss eq. 1, val top-k% recall."""

    name = "embedding"
    defaults = DEFAULTS
    metrics = {"val_top1": "top-1%", "val_top5": "top-5%", "val_orient": "true 45° bin nearest"}
    metrics_axis = "recall (%)"
    loss_label = "loss (eq. 1)"

    def train_data(self, config: dict) -> TileStore:
        return TileStore.from_config(config, "train", config["train"]["train_tiles"])

    def build(self, config: dict) -> EmbeddingModel:
        return EmbeddingModel.build(config)

    def sampler(self, data: TileStore, config: dict, seed: int) -> TripletBatchSampler:
        return TripletBatchSampler(data, config, seed)

    def samples_per_step(self, config: dict) -> int:
        return config["data"]["locations"] * config["data"]["views"]

    def forward(self, net, batch, device, channels_last):
        images = to_input(batch["images"].to(device, non_blocking=True), channels_last)
        maps = to_input(batch["maps"].to(device, non_blocking=True), channels_last)
        return net(images, maps)

    def loss(self, model, output, batch, device):
        return model.loss(output, batch["location"].to(device))

    def validator(self, config: dict):
        tcfg = config["train"]
        val_store = TileStore.from_config(config, "val", tcfg["val_tiles"])
        input_px = config["data"]["input_px"]
        poses = evaluation_poses(val_store, tcfg["val_pairs"], config["data"]["footprint_m"],
                                 config["seed"])
        images, maps = render_poses(val_store, poses, input_px)
        turned = [render_poses(val_store, Poses(poses.tile, poses.x, poses.y,
                                                poses.yaw + k * math.pi / 4, poses.footprint),
                               input_px)[1] for k in range(1, 8)]
        return lambda model: validation_recall(model, images, maps, turned)


EMBEDDING = EmbeddingTask()
TASK_MODULES = {"terrain": "train.terrain.task", "detector": "train.detection.task"}


def task_by_name(name: str) -> Task:
    if name == EMBEDDING.name:
        return EMBEDDING
    if name not in TASK_MODULES:
        raise ValueError(f"unknown task {name!r} (known: embedding, {', '.join(TASK_MODULES)})")
    return importlib.import_module(TASK_MODULES[name]).TASK


def task_of(config: dict) -> Task:
    return task_by_name(config.get("task", EMBEDDING.name))


def load_task_config(path: str | Path, overrides: list[str] | None = None) -> dict:
    """A run config: the YAML merged onto the defaults of its ``task`` (the embedding's
    :data:`train.config.DEFAULTS` when there is no ``task`` key), then ``overrides``."""
    with open(path) as f:
        raw = yaml.safe_load(f) or {}
    name = raw.get("task", EMBEDDING.name)
    if name == EMBEDDING.name:
        raw.pop("task", None)  # the embedding's configs carry no task key
    return merge(merge(task_by_name(name).defaults, raw), parse_overrides(overrides or []))


def atomic_save(obj, path: Path) -> None:
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def read_log(path: Path, up_to_step: int) -> list[dict]:
    if not path.exists():
        return []
    with open(path) as f:
        return [row for row in csv.DictReader(f) if int(row["step"]) <= up_to_step]


def write_log(path: Path, rows: list[dict], fields: list[str]) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fields, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def plot_curves(rows: list[dict], path: Path, task: Task = EMBEDDING) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([int(r["step"]) for r in rows])
    loss = np.array([float(r["loss"]) for r in rows])
    fig, (ax_loss, ax_val) = plt.subplots(1, 2, figsize=(10, 4))
    ax_loss.plot(steps, loss)
    ax_loss.set(xlabel="step", ylabel=task.loss_label, title="training loss")
    for (column, label), marker in zip(task.metrics.items(), "os^vD*"):
        val = [(int(r["step"]), float(r[column])) for r in rows if r[column] != ""]
        if val:
            vs, values = map(np.array, zip(*val))
            ax_val.plot(vs, 100 * values, f"{marker}-", label=label)
    if ax_val.lines:
        ax_val.legend()
    ax_val.set(xlabel="step", ylabel=task.metrics_axis, title="validation", ylim=(0, 100))
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def prepare_run_dir(config: dict, out: Path) -> None:
    """A run directory belongs to one config: resuming with another one is refused."""
    saved = out / CONFIG_NAME
    if saved.exists():
        if load_task_config(saved) != config:
            raise SystemExit(f"train: error: {out} holds a run with a different config; "
                             "pass a new --out")
    else:
        save_config(config, out)


class Trainer:
    """Model, optimiser, schedule and sampler of one process, and the training step itself
    (sampling + forward + loss + backward + optimiser) of the config's task: used by
    :func:`train` and by the throughput benchmark (train.bench_throughput), so both time the
    same code."""

    def __init__(self, config: dict, train_data, ctx: Distributed | None = None):
        """``train_data``: the task's training data (``task.train_data(config)``; a TileStore
        for the embedding). The caller seeds torch's global RNG (model initialisation)
        beforehand."""
        ctx = ctx or Distributed()
        tcfg = config["train"]
        self.task = task_of(config)
        self.ctx, self.device = ctx, ctx.device
        self.seed = sampling_seed(config["seed"], ctx.rank)
        self.sampler = self.task.sampler(train_data, config, self.seed)
        model = self.task.build(config)
        self.channels_last, self.use_bf16 = tcfg["channels_last"], bf16_enabled(tcfg, ctx.device)
        if self.channels_last:
            model = model.to(memory_format=torch.channels_last)
        self.model = model.to(ctx.device)   # unwrapped: checkpoints, validation
        self.net = self.model                # what the step runs forward through
        if ctx.enabled:
            self.net = torch.nn.parallel.DistributedDataParallel(
                self.model, device_ids=[ctx.device.index] if ctx.device.type == "cuda" else None)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=tcfg["lr"],
                                          weight_decay=tcfg["weight_decay"])
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(
            self.optimizer, lambda step: learning_rate_factor(step, tcfg))
        # Training samples per step: pairs for the embedding, patches or crops for the others.
        self.pairs_per_step = self.task.samples_per_step(config)

    def step(self) -> torch.Tensor:
        """One optimiser step on a fresh batch; returns the (detached) loss."""
        batch = self.sampler.sample()
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.use_bf16):
            output = self.task.forward(self.net, batch, self.device, self.channels_last)
        loss = self.task.loss(self.model, output, batch, self.device)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.scheduler.step()
        return loss.detach()

    def rank_state(self) -> dict:
        return {"sampler": self.sampler.state_dict(), "torch_rng": torch.get_rng_state()}

    def load_rank_state(self, state: dict) -> None:
        self.sampler.load_state_dict(state["sampler"])
        torch.set_rng_state(state["torch_rng"])


def warm_start(model: torch.nn.Module, run_dir: Path, quiet: bool = False) -> int:
    """Copy every parameter and buffer of ``run_dir``'s checkpoint whose name and shape match
    ``model``'s; the rest keep their initialisation. Returns how many tensors were copied."""
    path = run_dir / CHECKPOINT_NAME
    if not path.is_file():
        raise SystemExit(f"train: error: train.init_from: {path} does not exist")
    source = torch.load(path, map_location="cpu", weights_only=False)["model"]
    target = model.state_dict()
    copied = {name: tensor for name, tensor in source.items()
              if name in target and target[name].shape == tensor.shape}
    model.load_state_dict({**target, **copied})
    if not quiet:
        kept = sorted(set(target) - set(copied))
        print(f"warm start from {path}: {len(copied)} of {len(target)} tensors copied; "
              f"initialised afresh: {', '.join(kept) or 'none'}", file=sys.stderr)
    return len(copied)


def train(config: dict, out: Path, until_step: int | None = None) -> dict:
    """Train (or resume) the run in ``out``, up to ``until_step`` if given (then the run can be
    resumed); returns the last log row (rank 0; other ranks of a torchrun job return {})."""
    ctx = distributed_from_env()
    try:
        return _train(config, out, until_step, ctx)
    finally:
        ctx.close()


def _train(config: dict, out: Path, until_step: int | None, ctx: Distributed) -> dict:
    tcfg = config["train"]
    torch.set_num_threads(tcfg["threads"])
    if ctx.is_main:
        out.mkdir(parents=True, exist_ok=True)
        prepare_run_dir(config, out)
    ctx.barrier()
    if not ctx.is_main:
        prepare_run_dir(config, out)  # rank 0 wrote it: this only compares
    torch.manual_seed(config["seed"])

    task = task_of(config)
    train_data = task.train_data(config)
    if ctx.is_main:
        validate = task.validator(config)
    trainer = Trainer(config, train_data, ctx)
    model, optimizer, scheduler = trainer.model, trainer.optimizer, trainer.scheduler

    checkpoint_path, log_path = out / CHECKPOINT_NAME, out / LOG_NAME
    step, elapsed = 0, 0.0
    if checkpoint_path.exists():
        state = torch.load(checkpoint_path, map_location="cpu", weights_only=False)
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        saved_ranks = state.get("ranks") or [{"sampler": state["sampler"],
                                              "torch_rng": state["torch_rng"]}]
        if ctx.rank < len(saved_ranks):
            trainer.load_rank_state(saved_ranks[ctx.rank])
        step, elapsed = state["step"], state["elapsed_s"]
        if ctx.is_main:
            print(f"resuming {out} from step {step}", file=sys.stderr)
            if len(saved_ranks) != ctx.world_size:
                print(f"train: note: the checkpoint was written by {len(saved_ranks)} process(es), "
                      f"this job has {ctx.world_size}: ranks ≥ {len(saved_ranks)} start fresh "
                      "sampling streams and the effective batch changes", file=sys.stderr)
    elif tcfg["init_from"]:
        warm_start(model, REPO_ROOT / tcfg["init_from"], quiet=not ctx.is_main)
    rows = read_log(log_path, step) if ctx.is_main else []
    log_fields = LOG_FIELDS + list(task.metrics)
    stop = tcfg["steps"] if until_step is None else min(tcfg["steps"], until_step)

    def save_checkpoint():
        rank_states = ctx.gather(trainer.rank_state())  # a collective: every rank calls it
        if not ctx.is_main:
            return
        state = {"step": step, "elapsed_s": elapsed, "model": model.state_dict(),
                 "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
                 **rank_states[0]}
        if ctx.enabled:
            state.update(world_size=ctx.world_size, ranks=rank_states)
        atomic_save(state, checkpoint_path)

    samples_per_step = trainer.pairs_per_step * ctx.world_size
    model.train()
    losses, window_start = [], time.perf_counter()
    bar = tqdm(total=tcfg["steps"], initial=step, unit="it", mininterval=2, dynamic_ncols=True,
               disable=not ctx.is_main)
    while step < stop:
        start = time.perf_counter()
        loss = trainer.step()
        step += 1
        elapsed += time.perf_counter() - start
        losses.append(loss.item())
        bar.update(1)
        bar.set_postfix(loss=f"{losses[-1]:.4f}")

        log_now = step % tcfg["log_every"] == 0 or step == tcfg["steps"]
        val_now = step % tcfg["val_every"] == 0 or step == tcfg["steps"]
        if log_now or val_now:
            mean_loss = ctx.mean(float(np.mean(losses)))
            now = time.perf_counter()
            if ctx.is_main:
                row = {"step": step, "loss": f"{mean_loss:.6f}",
                       "lr": f"{scheduler.get_last_lr()[0]:.3e}",
                       "samples_per_s": f"{len(losses) * samples_per_step / (now - window_start):.1f}",
                       "elapsed_s": f"{elapsed:.1f}", **{column: "" for column in task.metrics}}
                if val_now:
                    was_training = model.training
                    model.eval()
                    scores = validate(model)
                    model.train(was_training)
                    row.update({k: f"{scores[k]:.4f}" for k in task.metrics})
                    shown = " ".join(f"{label} {scores[k]:.3f}" for k, label in task.metrics.items())
                    bar.write(f"step {step}: loss {row['loss']} val {shown}")
                rows.append(row)
                write_log(log_path, rows, log_fields)
            losses, window_start = [], time.perf_counter()
            if val_now and ctx.is_main:
                plot_curves(rows, out / PLOT_NAME, task)
        if step % tcfg["checkpoint_every"] == 0 or step == stop:
            save_checkpoint()
    bar.close()
    if ctx.enabled:
        print(f"rank {ctx.rank}/{ctx.world_size}: step {step}, sampling seed {trainer.seed}, "
              f"parameter checksum {parameter_checksum(model)}", file=sys.stderr)
    ctx.barrier()
    if not ctx.is_main:
        return {}
    if rows:
        plot_curves(rows, out / PLOT_NAME, task)
    return rows[-1] if rows else {}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, type=Path, help="experiment YAML")
    parser.add_argument("--out", required=True, type=Path, help="run directory")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="config overrides, e.g. train.steps=10")
    parser.add_argument("--until-step", type=int, metavar="N",
                        help="stop after step N with a checkpoint; run again to continue")
    args = parser.parse_args(argv)
    if not args.config.is_file():
        raise SystemExit(f"train: error: config {args.config} not found")
    if args.until_step is not None and args.until_step < 1:
        raise SystemExit(f"train: error: --until-step must be ≥ 1, got {args.until_step}")
    try:
        config = load_task_config(args.config, args.set)
    except (KeyError, ValueError) as error:
        raise SystemExit(f"train: error: {args.config}: {error}")
    train(config, args.out, args.until_step)
