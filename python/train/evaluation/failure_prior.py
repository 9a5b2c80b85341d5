"""What the motion model should assume where visual odometry fails (OdometryMotionModelParams,
cpp/include/aerloc/motion_model.hpp): a dead-reckoning study on the evaluation's own flight model.

    python -m train.evaluate failure-prior --out docs/results/odometry/failure_prior

Flights of train.sim.simulate (the evaluation's kinematics: a speed random walk and a turn of
N(0, 5°) per step, steering back near the edges) over an empty square of the evaluation areas'
size; no imagery, so nothing of val is used. In each flight, runs of L failed steps start at
random steps; each candidate prior extrapolates the motion of the steps before the run (exact
odometry: the truth's body-frame steps) and is scored by its distance to the truth at the end of
the run. Candidates: hold still, the mean of the last N steps (N = 1 repeats the last step), the
same with no turn (what the mean's turn costs), and with the turn shrunk by its own standard
error (shrunk_turn: kept where the window shows a sustained turn, dropped where its turns are
noise). The same runs are scored on sustained turns too (loiter_steps: a constant turn rate,
as in a loiter or a survey leg's end), where a prior without the turn flies straight out of
the circle. Writes OUT.json and OUT.md.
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


LOITER_TURN_DEG = (2.0, 6.0)  # sustained turn rates per step, either way (a 50–160 m radius at 5.5 m/step)
LOITER_NOISE_DEG = 1.0        # the turn's wobble around that rate, per step


def shrunk_turn(turns: np.ndarray) -> float:
    """The window's mean turn shrunk towards zero by its standard error (positive-part
    James–Stein): m · max(0, 1 − SE²/m²), SE = s/√n. A sustained turn (|m| ≫ SE) is kept nearly
    whole; the mean of white-noise turns (|m| ≈ SE) mostly vanishes. The node's
    MotionPrior::kRecentMeanShrunkTurn (cpp/include/aerloc/motion_model.hpp)."""
    mean = float(turns.mean())
    if len(turns) < 2 or mean == 0.0:  # one step has no spread to judge its turn by
        return 0.0
    se2 = float(turns.var(ddof=1)) / len(turns)
    return mean * max(0.0, 1.0 - se2 / mean ** 2)


def candidates(history: np.ndarray) -> dict[str, np.ndarray]:
    """The priors compared, from the valid steps before a run (newest last)."""
    priors = {"hold still": np.zeros(3)}
    for window in WINDOWS:
        mean = history[-window:].mean(axis=0)
        priors[f"mean of last {window}"] = mean
        priors[f"mean of last {window}, no turn"] = np.array([mean[0], mean[1], 0.0])
        if window > 1:
            priors[f"mean of last {window}, turn shrunk"] = np.array([mean[0], mean[1], shrunk_turn(history[-window:, 2])])
    return priors


def loiter_steps(count: int, rng: np.random.Generator) -> np.ndarray:
    """Body-frame steps of a sustained turn: the flight model's mean speed, a turn rate drawn
    from ±LOITER_TURN_DEG with LOITER_NOISE_DEG of wobble per step."""
    rate = math.radians(rng.uniform(*LOITER_TURN_DEG)) * rng.choice([-1.0, 1.0])
    turns = rate + math.radians(LOITER_NOISE_DEG) * rng.standard_normal(count)
    return np.stack([np.full(count, 5.5), np.zeros(count), turns], axis=1)


def retrace(steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The poses that body-frame steps lead through from the origin, heading east."""
    x, y, yaw = [0.0], [0.0], [0.0]
    for step in steps:
        next_x, next_y = extrapolate(x[-1], y[-1], yaw[-1], step, 1)
        x.append(next_x)
        y.append(next_y)
        yaw.append(yaw[-1] + step[2])
    return np.array(x), np.array(y), np.array(yaw)


def study(flights: int, runs_per_length: int, seed: int, loiter: bool = False) -> dict[str, dict[int, list[float]]]:
    """End-of-run error (m) of every prior, per run length: over the evaluation's flight model,
    or (loiter) over sustained turns of the same number of steps."""
    rng = np.random.default_rng(seed)
    area = empty_area(AREA_M)
    errors: dict[str, dict[int, list[float]]] = {}
    for _ in range(flights):
        if loiter:
            steps = loiter_steps(HISTORY + max(RUN_LENGTHS) * 4, rng)
            xs, ys, yaws = retrace(steps)
        else:
            flight = simulate_flight(area, 3000, rng, distance_m=4000.0)
            xs, ys, yaws = flight.x, flight.y, flight.yaw
            steps = body_steps(xs, ys, yaws)
        for length in RUN_LENGTHS:
            for _ in range(runs_per_length):
                start = int(rng.integers(HISTORY, len(steps) - length + 1))
                truth = xs[start + length], ys[start + length]
                for name, step in candidates(steps[:start]).items():
                    x, y = extrapolate(xs[start], ys[start], yaws[start], step, length)
                    errors.setdefault(name, {}).setdefault(length, []).append(math.hypot(x - truth[0], y - truth[1]))
    return errors


def summary(errors: dict[str, dict[int, list[float]]]) -> dict:
    return {name: {str(length): {"median_m": float(np.median(values)), "p90_m": float(np.percentile(values, 90)),
                                 "runs": len(values)}
                   for length, values in by_length.items()}
            for name, by_length in errors.items()}


def table(result: dict, title: str) -> str:
    lines = [title, "", "| prior | " + " | ".join(f"L = {length}" for length in RUN_LENGTHS) + " |",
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
    loiter = summary(study(args.flights, args.runs, args.seed, loiter=True))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text(args.out.with_suffix(".json"), json.dumps({"flights": args.flights, "runs": args.runs, "seed": args.seed,
                                                          "errors": result, "loiter_errors": loiter}, indent=1) + "\n")
    common = f"median / 90th percentile (m), seed {args.seed} (python -m train.evaluate failure-prior)"
    text = (table(result, f"Dead reckoning over runs of failed odometry: error at the end of the run, {common}; "
                          f"{args.flights} simulated flights of 4 km (the evaluation's flight model)")
            + "\n" + table(loiter, f"The same over sustained turns: {args.flights} turns of "
                                    f"{LOITER_TURN_DEG[0]:g}–{LOITER_TURN_DEG[1]:g}° per step either way, "
                                    f"{LOITER_NOISE_DEG:g}° of wobble, 5.5 m per step; {common}"))
    write_text(args.out.with_suffix(".md"), text)
    print(text, end="")
    return 0
