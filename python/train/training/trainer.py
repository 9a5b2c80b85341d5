"""Train a network: the embedding (paper §IV.B), the terrain classifier or the detector (issue 7).

    python -m train.train --config train/configs/skeleton.yaml --out ../runs/skeleton
    torchrun --nproc_per_node=4 -m train.train --config train/configs/paper.yaml --out ../runs/paper
    python -m train.train --config train/configs/terrain.yaml --out ../runs/terrain

A config's ``task`` key picks what is trained (train.training.task): absent, the embedding;
otherwise the task module it names supplies the task and its config defaults.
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
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..core.atomic import atomic_path
from ..core.config import CONFIG_NAME, REPO_ROOT, save_config
from .distributed import Distributed, distributed_from_env, parameter_checksum, sampling_seed
from .task import Task, load_task_config, task_of

CHECKPOINT_NAME = "checkpoint.pt"
LOG_NAME = "log.csv"
PLOT_NAME = "curves.png"
LOG_FIELDS = ["step", "loss", "lr", "samples_per_s", "elapsed_s"]  # then the task's metrics


def bf16_enabled(train_config: dict, device: torch.device | None = None) -> bool:
    """``bf16: auto`` enables bf16 autocast only where the CPU has AVX-512 (BF16): on an
    AVX2-only CPU autocast emulates bf16, far slower than fp32 (../shared/docs/toolchain.md). On
    CUDA, auto means the GPU supports bf16."""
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


def plot_curves(rows: list[dict], path: Path, task: Task) -> None:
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


def initialise_from(trainer: "Trainer", config: dict, source: Path, quiet: bool) -> None:
    """``train.init_from``: a run directory (its checkpoint, :func:`warm_start`) or an export
    (a directory with model.yaml: every weight of the same shape, through the task's
    ``load_export``)."""
    if (source / "model.yaml").is_file() and not (source / CHECKPOINT_NAME).is_file():
        try:
            fresh = trainer.task.load_export(trainer.model, source, trainer.sampler, config)
        except (OSError, ValueError) as error:
            raise SystemExit(f"train: error: train.init_from: {error}") from error
        if not quiet:
            print(f"warm start from the export in {source}: every weight but "
                  f"{', '.join(fresh) or 'none'} (initialised afresh)", file=sys.stderr)
    else:
        warm_start(trainer.model, source, quiet)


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
        initialise_from(trainer, config, REPO_ROOT / tcfg["init_from"], quiet=not ctx.is_main)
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


def run_parser(description: str) -> argparse.ArgumentParser:
    """The arguments of a command that trains into a run directory: --config, --out, --set."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--config", required=True, type=Path, help="experiment YAML")
    parser.add_argument("--out", required=True, type=Path, help="run directory")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="config overrides, e.g. train.steps=10")
    return parser


def run_config(args: argparse.Namespace, command: str) -> dict:
    """The config of ``run_parser``'s arguments, or a one-line error naming ``command``."""
    if not args.config.is_file():
        raise SystemExit(f"{command}: error: config {args.config} not found")
    try:
        return load_task_config(args.config, args.set)
    except (KeyError, ValueError) as error:
        raise SystemExit(f"{command}: error: {args.config}: {error}")


def main(argv: list[str] | None = None) -> None:
    parser = run_parser(__doc__.split("\n\n")[0])
    parser.add_argument("--until-step", type=int, metavar="N",
                        help="stop after step N with a checkpoint; run again to continue")
    args = parser.parse_args(argv)
    config = run_config(args, "train")
    if args.until_step is not None and args.until_step < 1:
        raise SystemExit(f"train: error: --until-step must be ≥ 1, got {args.until_step}")
    train(config, args.out, args.until_step)
