"""Locked within N steps, against N, for several runs of the flights harness (issue 18 item 5:
lock time against the area's size, or uniform against retrieval-seeded initialisation).

    python -m train.evaluate lock-curves --run "26 km², retrieval=out/eval/paper" \\
        --run "152 km², retrieval=out/eval/large_retrieval" --min-steps 600 --out docs/results/large_area/lock_curves

A flight is *locked within N steps* when its lock (below 95 m from that step to the end of the
flight, ``stays_converged_step`` of train.evaluation.metrics) starts before step N. Only the flights
of the run's variant (the base imagery unless ``@VARIANT`` names one) of at least ``--min-steps``
steps count, so that every curve is defined up to there (a short flight cannot show a late lock). Writes OUT.png (one curve per run) and OUT.md (the table at
the marked steps).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..core.atomic import write_text
from .flights.figures import save_png

MARKED_STEPS = (30, 100, 200, 300, 500)


def lock_steps(run_dir: Path, min_steps: int, variant: str = "none") -> list[int | None]:
    """The lock step (None: never locked) of every flight of ``variant`` (default the base
    imagery) of ``run_dir`` with at least ``min_steps`` steps."""
    trajectories = sorted((run_dir / "trajectories").glob("*.json"))
    if not trajectories:
        raise ValueError(f"{run_dir}: no trajectories/*.json (not a flights run?)")
    steps = []
    for path in trajectories:
        result = json.loads(path.read_text())
        if result.get("error") or result.get("variant", "none") != variant or result["steps"] < min_steps:
            continue
        steps.append(result["stays_converged_step"])
    if not steps:
        raise ValueError(f"{run_dir}: no flight of variant {variant} of at least {min_steps} steps")
    return steps


def locked_within(steps: list[int | None], horizon: int) -> np.ndarray:
    """Share of the flights locked within N steps, for N = 0 … horizon."""
    first = np.array([s if s is not None else np.iinfo(np.int64).max for s in steps], dtype=np.int64)
    return np.array([np.mean(first < n) for n in range(horizon + 1)])


def parse_run(text: str) -> tuple[str, Path, str]:
    """LABEL=DIRECTORY[@VARIANT] → (label, directory, variant; "none", the base imagery, by default)."""
    label, sep, directory = text.rpartition("=")
    directory, at, variant = directory.partition("@")
    if not sep or not label or not directory or (at and not variant):
        raise argparse.ArgumentTypeError(f"--run needs LABEL=DIRECTORY[@VARIANT], not {text!r}")
    return label, Path(directory), variant or "none"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run", dest="runs", type=parse_run, action="append", required=True,
                        help="LABEL=DIRECTORY[@VARIANT] of a flights run (repeat; one curve each; "
                             "the base imagery unless VARIANT is named)")
    parser.add_argument("--min-steps", type=int, default=600, help="only flights at least this long (default 600)")
    parser.add_argument("--out", type=Path, required=True, help="output stem: writes OUT.png and OUT.md")


def run(args) -> int:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if args.min_steps < max(MARKED_STEPS):
        raise SystemExit(f"evaluate lock-curves: error: --min-steps must be at least {max(MARKED_STEPS)}")
    try:
        curves = {label: (lock_steps(directory, args.min_steps, variant),
                          f"{directory} ({variant})" if variant != "none" else f"{directory}")
                  for label, directory, variant in args.runs}
    except ValueError as error:
        raise SystemExit(f"evaluate lock-curves: error: {error}")
    lines = [f"Locked within N steps (flights of ≥ {args.min_steps} steps; "
             "python -m train.evaluate lock-curves)", "",
             "| run | flights | " + " | ".join(f"N = {n}" for n in MARKED_STEPS) + " | run directory |",
             "|---|---|" + "---|" * len(MARKED_STEPS) + "---|"]
    figure, axis = plt.subplots(figsize=(7, 4.5))
    for label, (steps, directory) in curves.items():
        share = locked_within(steps, args.min_steps)
        axis.plot(np.arange(len(share)), 100 * share, label=f"{label} ({len(steps)} flights)")
        lines.append(f"| {label} | {len(steps)} | " + " | ".join(f"{100 * share[n]:.1f}%" for n in MARKED_STEPS)
                     + f" | {directory} |")
    axis.set_xlabel("step N")
    axis.set_ylabel("locked within N steps (%)")
    axis.set_ylim(0, 100)
    axis.grid(alpha=0.3)
    axis.legend()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    figure.tight_layout()
    save_png(figure, args.out.with_suffix(".png"))
    plt.close(figure)
    write_text(args.out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0
