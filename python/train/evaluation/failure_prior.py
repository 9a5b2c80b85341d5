"""What the motion model should assume where visual odometry fails (OdometryMotionModelParams,
cpp/include/aerloc/motion_model.hpp): a dead-reckoning study on the evaluation's own flight model.

    python -m train.evaluate failure-prior --out docs/results/odometry/failure_prior

Flights of train.sim.simulate (the evaluation's kinematics: a speed random walk and a turn of
N(0, 5°) per step, steering back near the edges) over an empty square of the evaluation areas'
size; no imagery, so nothing of val is used. In each flight, runs of L failed steps start at
random steps; each candidate prior extrapolates the motion of the steps before the run (exact
odometry: the truth's body-frame steps) and is scored by its distance to the truth at the end of
the run. Candidates: hold still, the mean of the last N steps (N = 1 repeats the last step), and
the same with no turn (what the mean's turn costs). Writes OUT.json and OUT.md.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from ..core.atomic import write_text
from ..core.geometry import GeoTransform, wrap_angle
from ..sim.area import Area
from ..sim.simulate import simulate_flight

RUN_LENGTHS = (5, 10, 20, 40)
WINDOWS = (1, 5, 10, 20)
AREA_M = 4000.0        # about the evaluation areas' side (docs/evaluation.md)
HISTORY = 30           # valid steps before a run, so that every window is full


def empty_area(side_m: float, gsd: float = 1.0) -> Area:
    """An area of side_m × side_m whose mosaics are never read (the flight model needs its extent)."""
    pixels = int(round(side_m / gsd))
    blank = np.broadcast_to(np.zeros(1, np.uint8), (pixels, pixels, 3))
    return Area(blank, blank, GeoTransform(0.0, side_m, gsd), "EPSG:32618")


def body_steps(x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Per step (forward, left, turn) in the body frame at t−1: what exact odometry measures."""
    dx, dy = np.diff(x), np.diff(y)
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    turns = np.array([wrap_angle(t) for t in np.diff(yaw)])
    return np.stack([c * dx + s * dy, -s * dx + c * dy, turns], axis=1)


def extrapolate(x: float, y: float, yaw: float, step: np.ndarray, count: int) -> tuple[float, float]:
    """Where `count` repetitions of one body-frame step (forward, left, turn) lead (eq. 3, no noise)."""
    for _ in range(count):
        x, y = x + math.cos(yaw) * step[0] - math.sin(yaw) * step[1], y + math.sin(yaw) * step[0] + math.cos(yaw) * step[1]
        yaw += step[2]
    return x, y


def candidates(history: np.ndarray) -> dict[str, np.ndarray]:
    """The priors compared, from the valid steps before a run (newest last)."""
    priors = {"hold still": np.zeros(3)}
    for window in WINDOWS:
        mean = history[-window:].mean(axis=0)
        priors[f"mean of last {window}"] = mean
        priors[f"mean of last {window}, no turn"] = np.array([mean[0], mean[1], 0.0])
    return priors


def study(flights: int, runs_per_length: int, seed: int) -> dict[str, dict[int, list[float]]]:
    """End-of-run error (m) of every prior, per run length."""
    rng = np.random.default_rng(seed)
    area = empty_area(AREA_M)
    errors: dict[str, dict[int, list[float]]] = {}
    for _ in range(flights):
        flight = simulate_flight(area, 3000, rng, distance_m=4000.0)
        steps = body_steps(flight.x, flight.y, flight.yaw)
        for length in RUN_LENGTHS:
            for _ in range(runs_per_length):
                start = int(rng.integers(HISTORY, len(steps) - length + 1))
                truth = flight.x[start + length], flight.y[start + length]
                for name, step in candidates(steps[:start]).items():
                    x, y = extrapolate(flight.x[start], flight.y[start], flight.yaw[start], step, length)
                    errors.setdefault(name, {}).setdefault(length, []).append(math.hypot(x - truth[0], y - truth[1]))
    return errors


def summary(errors: dict[str, dict[int, list[float]]]) -> dict:
    return {name: {str(length): {"median_m": float(np.median(values)), "p90_m": float(np.percentile(values, 90)),
                                 "runs": len(values)}
                   for length, values in by_length.items()}
            for name, by_length in errors.items()}


def table(result: dict, flights: int, seed: int) -> str:
    lines = [f"Dead reckoning over runs of failed odometry: error at the end of the run, median / 90th "
             f"percentile (m); {flights} simulated flights of 4 km, seed {seed} "
             "(python -m train.evaluate failure-prior)", "",
             "| prior | " + " | ".join(f"L = {length}" for length in RUN_LENGTHS) + " |",
             "|---|" + "---|" * len(RUN_LENGTHS)]
    for name, by_length in result.items():
        cells = [f"{by_length[str(n)]['median_m']:.1f} / {by_length[str(n)]['p90_m']:.1f}" for n in RUN_LENGTHS]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--flights", type=int, default=300, help="simulated flights (default 300)")
    parser.add_argument("--runs", type=int, default=3, help="failure runs per flight and run length (default 3)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, required=True, help="output stem: writes OUT.json and OUT.md")


def run(args) -> int:
    if args.flights < 1 or args.runs < 1:
        raise SystemExit("evaluate failure-prior: error: --flights and --runs must be at least 1")
    result = summary(study(args.flights, args.runs, args.seed))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text(args.out.with_suffix(".json"), json.dumps({"flights": args.flights, "runs": args.runs,
                                                          "seed": args.seed, "errors": result}, indent=1) + "\n")
    text = table(result, args.flights, args.seed)
    write_text(args.out.with_suffix(".md"), text)
    print(text, end="")
    return 0
