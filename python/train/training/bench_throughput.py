"""Training throughput: pairs per second of the real training step, per configuration.

    python -m train.bench_throughput                          # configs cpu and paper
    python -m train.bench_throughput --configs cpu skeleton --min-seconds 60
    python -m train.bench_throughput --set data.locations=5   # overrides for every config

Each configuration builds what train.train builds (train.training.trainer.Trainer: sampler, both branches,
Adam, schedule) and runs ``--warmup`` untimed steps, then at least ``--steps`` timed ones (more
until ``--min-seconds`` have passed, so fast configs average over many steps) of
``Trainer.step``: batch sampling (rendering + random erasing) + forward + loss (eq. 1) +
backward + optimiser step, exactly as in training. One step trains on locations × views pairs;
the result is pairs per second, and the ratio between the first configuration and each other
one, so later changes can be compared as ratios on a machine whose absolute speed varies.
Sampling draws from the first ``--train-tiles`` train tiles (the batch renders at most
``locations`` tiles either way; this keeps the full-resolution cache of the paper config small).
"""
from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import sys
import time
from pathlib import Path

import torch

from ..core.atomic import write_text
from ..core.config import CONFIG_DIR, load_config
from ..embedding.data import TileStore
from ..embedding.model import parameter_count
from .trainer import Trainer


def config_path(name: str) -> Path:
    """A shipped config by name (``cpu`` → configs/cpu.yaml) or a path."""
    path = Path(name)
    if path.suffix not in (".yaml", ".yml"):
        path = CONFIG_DIR / f"{name}.yaml"
    if not path.is_file():
        raise SystemExit(f"bench_throughput: error: config {path} not found")
    return path


def measure(config: dict, warmup: int, steps: int, train_tiles: int | None,
            min_seconds: float = 0.0) -> dict:
    """Time at least ``steps`` training steps, and more until ``min_seconds`` have passed, after
    ``warmup`` untimed ones; pairs per second and per-step times."""
    tcfg = config["train"]
    torch.set_num_threads(tcfg["threads"])
    torch.manual_seed(config["seed"])
    store = TileStore.from_config(config, "train", train_tiles)
    trainer = Trainer(config, store)
    trainer.model.train()
    for _ in range(warmup):
        trainer.step()
    times = []
    while len(times) < steps or sum(times) < min_seconds:
        start = time.perf_counter()
        trainer.step().item()
        times.append(time.perf_counter() - start)
    pairs = trainer.pairs_per_step
    return {"pairs_per_step": pairs, "steps": len(times), "warmup": warmup,
            "seconds_per_step_median": statistics.median(times),
            "seconds_per_step_mean": sum(times) / len(times),
            "pairs_per_s": pairs * steps / sum(times),
            "input_px": config["data"]["input_px"], "threads": tcfg["threads"],
            "bf16": trainer.use_bf16, "channels_last": trainer.channels_last,
            "parameters": {"image": parameter_count(trainer.model.image),
                           "map": parameter_count(trainer.model.map)},
            "max_rss_gib_so_far": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", nargs="+", default=["cpu", "paper"],
                        help="config names in train/configs or YAML paths (the first is the "
                             "reference of the ratios)")
    parser.add_argument("--warmup", type=int, default=1, help="untimed steps per config")
    parser.add_argument("--steps", type=int, default=2, help="timed steps per config, at least")
    parser.add_argument("--min-seconds", type=float, default=20.0,
                        help="keep timing steps until this much time has passed")
    parser.add_argument("--train-tiles", type=int, default=64,
                        help="sample from the first N train tiles (0: all)")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="config overrides applied to every config")
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.warmup < 0:
        raise SystemExit("bench_throughput: error: --steps must be ≥ 1 and --warmup ≥ 0")
    paths = [config_path(name) for name in args.configs]

    print(f"{platform.processor() or platform.machine()}, torch {torch.__version__}, "
          f"CPU capability {torch.backends.cpu.get_cpu_capability()}", file=sys.stderr)
    results = {}
    for name, path in zip(args.configs, paths):
        config = load_config(path, args.set)
        result = measure(config, args.warmup, args.steps, args.train_tiles or None,
                         args.min_seconds)
        results[name] = result
        print(f"{name:>10}: {result['pairs_per_s']:8.2f} pairs/s  "
              f"({result['pairs_per_step']} pairs per step, median "
              f"{result['seconds_per_step_median']:.3f} s/step over {result['steps']} steps, "
              f"{result['input_px']} px, {result['threads']} threads, "
              f"bf16 {'on' if result['bf16'] else 'off'}, "
              f"peak RSS {result['max_rss_gib_so_far']:.1f} GiB)", flush=True)
    reference = args.configs[0]
    ratios = {name: results[reference]["pairs_per_s"] / r["pairs_per_s"]
              for name, r in results.items() if name != reference}
    for name, ratio in ratios.items():
        print(f"ratio {reference} / {name}: {ratio:.2f} (pairs/s)")
    if args.json:
        payload = {"results": results, "ratios_to_first": ratios, "overrides": args.set}
        write_text(args.json, json.dumps(payload, indent=1) + "\n")
