"""Calibrated measurement likelihood for the descriptor filter (issue 14), from TRAINING tiles only.

    python -m train.calibrate --models models            (writes models/likelihood.yaml and
                                                          docs/likelihood_reliability.png)

The paper's P(z|x) = (64 − z)/64 is a guess at how the descriptor distance z between the camera's
embedding and the map grid's interpolated descriptor behaves. This measures it, the way the node
sees it: a patchwork area of training tiles (never val) and its descriptor grid (python -m
train.grid at ``--spacing``, by default train.grid's: the interpolation error of the grid is part
of z, so a table fits the spacing it was fitted through best), camera views rendered
at random poses and altitudes (train.sim.simulate) and cut as the node cuts them
(train.evaluation.flights.worker.node_view), and z against the grid at
- the true pose;
- nearby poses: 20–200 m away, heading within a few degrees;
- other orientations: the same place, heading 30°–330° off;
- far poses: anywhere else in the area (≥ 300 m away).
From these it fits a monotone (non-increasing) log-likelihood ratio LLR(z) = log p(z | true) −
log p(z | other) by pool-adjacent-violators on 1-unit bins of z, floored at its value at the 99.5th
percentile of the true distances (a single frame can never weigh a particle down more than a
true match occasionally does), and writes it, with the exponent the node tempers it by
(consecutive frames overlap, EXPONENT), as a piecewise-linear table that the node reads
(cpp/include/aerloc/likelihood.hpp, `aerloc_node --likelihood calibrated`). The area's left half
fits the table, its right half (other tiles) checks it: the reliability diagram (predicted
P(true | z) with the check set's prior against the observed share of true poses) and the z
histograms go to the figure. Rerun after every model change; the file records the models' hashes
and the node refuses a table made for another map model.
"""
from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import onnxruntime
import yaml

from ..core.atomic import atomic_path, write_text
from ..core.config import REPO_ROOT, data_root
from ..grid.build import DEFAULT_SPACING_M, sha256
from ..grid.format import read_grid
from ..sim.area import load_area, pick_tiles, write_area
from ..sim.simulate import Flight, render_camera
from .flights.worker import node_view

FORMAT = "aerloc-likelihood-1"
AREA = {"name": "calibration_train", "columns": 8, "crs": "EPSG:32618", "origin": [500000.0, 4400000.0], "gsd": 0.9,
        "aerial_quality": 85, "map_quality": 90}
AREA_TILES = {"split": "train", "available": 1096, "seed": 14, "start": 0, "count": 48}
FOOTPRINT_M, IMAGE_PX = 115.2, 128  # the evaluation camera (configs/eval: camera)
SCALE_RANGE = (0.8, 1.25)           # train.sim.simulate.FlightParameters' altitude factors
BIN = 1.0                            # z bin width of the table
# The table is one frame's ratio; the node multiplies it by EXPONENT. Consecutive frames 5 m apart
# (train.simulate's mean speed at 1 step/s) under a 115 m footprint see mostly the same ground, so
# their ratios are far from independent: about footprint / (2 × step) ≈ 10 frames carry one
# frame's worth of new evidence. On the evaluation flights the untempered table locks onto wrong
# places (docs/results/tracking.md).
EXPONENT = 0.1


def pav_non_increasing(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted least-squares non-increasing fit (pool-adjacent-violators)."""
    blocks: list[list[float]] = []  # [mean, weight, count]
    for value, weight in zip(values, weights):
        blocks.append([float(value), float(weight), 1])
        while len(blocks) > 1 and blocks[-2][0] < blocks[-1][0]:
            m2, w2, c2 = blocks.pop()
            m1, w1, c1 = blocks.pop()
            w = w1 + w2
            blocks.append([(m1 * w1 + m2 * w2) / w if w > 0 else (m1 + m2) / 2, w, c1 + c2])
    return np.concatenate([np.full(count, mean) for mean, _, count in blocks])


def fit_llr(true_z: np.ndarray, other_z: np.ndarray, z_max: float) -> dict:
    """The table: bin centres z, LLR(z) non-increasing and floored (see the module docstring)."""
    edges = np.arange(0.0, z_max + BIN, BIN)
    n_true, _ = np.histogram(np.clip(true_z, 0, z_max - 1e-9), edges)
    n_other, _ = np.histogram(np.clip(other_z, 0, z_max - 1e-9), edges)
    # Half a count in every bin, so that empty bins have a finite ratio.
    raw = np.log((n_true + 0.5) / (n_true.sum() + 0.5 * len(n_true))) - \
        np.log((n_other + 0.5) / (n_other.sum() + 0.5 * len(n_other)))
    fitted = pav_non_increasing(raw, n_true + n_other + 1.0)
    centres = (edges[:-1] + edges[1:]) / 2
    floor = float(np.interp(np.percentile(true_z, 99.5), centres, fitted))
    return {"z": centres, "llr": np.maximum(fitted, floor), "floor": floor}


def evaluate_llr(table: dict, z: np.ndarray) -> np.ndarray:
    """The node's evaluation: linear between the knots, constant beyond them."""
    return np.interp(z, table["z"], table["llr"])


def ensure_area_and_grid(models: Path, cache: Path, spacing: float, log=print) -> tuple[Path, Path]:
    area_dir = cache / "area"
    spec = dict(AREA, tiles=pick_tiles(AREA_TILES["split"], AREA_TILES["available"], AREA_TILES["seed"], [],
                                       AREA_TILES["start"], AREA_TILES["count"]))
    if not (area_dir / "area.yaml").is_file():
        log(f"calibrate: building a {len(spec['tiles'])}-tile training area in {area_dir}")
        write_area(spec, area_dir, data_root())
    grid = cache / f"grid.{sha256(models / 'map.onnx')[:12]}.{spacing:g}m.bin"
    if not grid.is_file():
        log(f"calibrate: computing its grid → {grid} (minutes)")
        # Absolute paths: the child runs in python/, where the caller's relative ones do not resolve.
        result = subprocess.run([sys.executable, "-m", "train.grid", "--area", str(area_dir.resolve()),
                                 "--models", str(models.resolve()), "--spacing", str(spacing),
                                 "--out", str(grid.resolve())], cwd=REPO_ROOT / "python", stderr=subprocess.PIPE, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"train.grid failed: {result.stderr.strip().splitlines()[-1:]}")
    return area_dir, grid


def sample_distances(area_dir: Path, grid_path: Path, models: Path, samples: int, seed: int) -> dict:
    """z at the true pose and at the three kinds of other pose, for ``samples`` random views;
    also each view's x (the fit / check split)."""
    area, grid = load_area(area_dir), read_grid(grid_path)
    rng = np.random.default_rng(seed)
    margin = FOOTPRINT_M
    x0, y1 = grid.node_position(0, 0)
    x1, y0 = grid.node_position(grid.width - 1, grid.height - 1)
    n = samples
    x, y = rng.uniform(x0 + margin, x1 - margin, n), rng.uniform(y0 + margin, y1 - margin, n)
    yaw, scale = rng.uniform(-math.pi, math.pi, n), rng.uniform(*SCALE_RANGE, n)
    frames = render_camera(area, Flight(x, y, yaw, scale), FOOTPRINT_M, IMAGE_PX)
    mpp = FOOTPRINT_M * scale / IMAGE_PX
    views = np.stack([node_view(frame, m, grid.footprint_m, grid.input_px) for frame, m in zip(frames, mpp)])
    session = onnxruntime.InferenceSession(str(models / "image.onnx"), providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name
    inputs = views.astype(np.float32).transpose(0, 3, 1, 2)
    descriptors = np.concatenate([session.run(None, {name: inputs[i:i + 64]})[0] for i in range(0, n, 64)])

    def z_at(px, py, pyaw):
        g = np.array([grid.interpolate(a, b, c) for a, b, c in zip(px, py, pyaw)], dtype=object)
        ok = np.array([v is not None for v in g])
        out = np.full(n, np.nan)
        out[ok] = np.linalg.norm(descriptors[ok] - np.stack(g[ok]).astype(np.float64), axis=1)
        return out

    r, direction = rng.uniform(20, 200, n), rng.uniform(-math.pi, math.pi, n)
    far_x, far_y = rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)
    too_close = np.hypot(far_x - x, far_y - y) < 300
    far_x[too_close] = np.where(x[too_close] < (x0 + x1) / 2, x1 - 1, x0 + 1)
    return {"x": x, "split_x": (x0 + x1) / 2, "radius": grid.radius,
            "true": z_at(x, y, yaw),
            "nearby": z_at(x + r * np.cos(direction), y + r * np.sin(direction), yaw + rng.normal(0, math.radians(3), n)),
            "rotated": z_at(x, y, yaw + rng.uniform(math.radians(30), math.radians(330), n)),
            "far": z_at(far_x, far_y, rng.uniform(-math.pi, math.pi, n))}


OTHERS = ("nearby", "rotated", "far")


def reliability(table: dict, true_z: np.ndarray, other_z: np.ndarray, bins: int = 10) -> list[dict]:
    """Predicted P(true | z) = σ(LLR(z) + log prior odds) with the set's own prior, binned, against
    the observed share of true poses in each bin."""
    z = np.concatenate([true_z, other_z])
    label = np.concatenate([np.ones(len(true_z)), np.zeros(len(other_z))])
    prior = math.log(len(true_z) / len(other_z))
    p = 1 / (1 + np.exp(-(evaluate_llr(table, z) + prior)))
    edges = np.linspace(0, 1, bins + 1)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (p >= lo) & ((p < hi) | (hi == 1))
        if inside.any():
            rows.append({"predicted": float(p[inside].mean()), "observed": float(label[inside].mean()),
                         "count": int(inside.sum())})
    return rows


def plot(table: dict, fit: dict, check: dict, rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    bins = np.arange(0, table["z"][-1] + 1, 1.0)
    for key, colour in (("true", "C2"), ("nearby", "C1"), ("rotated", "C4"), ("far", "C3")):
        axes[0].hist(check[key], bins=bins, density=True, histtype="step", lw=1.5, color=colour, label=key)
    axes[0].set(xlabel="descriptor distance z", ylabel="density", title="z on check tiles (right half)")
    axes[0].legend()
    axes[1].plot(table["z"], table["llr"], "k-", lw=2, label="calibrated LLR (fit: left half)")
    radius = fit["radius"]
    paper = np.log(np.clip((2 * radius - table["z"]) / (2 * radius), 1e-3, 1))
    axes[1].plot(table["z"], paper - paper.max(), "C0--", label="paper: log((64 − z)/64), shifted")
    axes[1].set(xlabel="z", ylabel="log-likelihood ratio", title="LLR(z) = log p(z|true) − log p(z|other)")
    axes[1].legend()
    axes[2].plot([0, 1], [0, 1], color="0.6", lw=1)
    axes[2].plot([r["predicted"] for r in rows], [r["observed"] for r in rows], "o-", color="k")
    for r in rows:
        axes[2].annotate(str(r["count"]), (r["predicted"], r["observed"]), fontsize=7, xytext=(3, -9),
                         textcoords="offset points")
    axes[2].set(xlabel="predicted P(true | z)", ylabel="observed share of true poses", xlim=(0, 1), ylim=(0, 1),
                title="reliability on the check tiles")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=110, format="png")
    plt.close(figure)


def table_text(table: dict, models: Path, stats: dict) -> str:
    numbers = lambda values: "[" + ", ".join(f"{v:.4f}" for v in values) + "]"  # noqa: E731
    lines = [f"# Calibrated descriptor likelihood: python -m train.calibrate --models {models} (regenerate after",
             "# every model change). LLR(z) = log p(z | true pose) − log p(z | other pose), linear between the",
             "# knots, constant beyond; floor = the LLR at the 99.5th percentile of the true distances; the node",
             "# multiplies the table by exponent (consecutive frames overlap: train.evaluation.calibrate.EXPONENT).",
             f"format: {FORMAT}",
             f"image_model_sha256: {sha256(models / 'image.onnx')}",
             f"map_model_sha256: {sha256(models / 'map.onnx')}",
             f"samples: {stats['samples']}",
             f"true_z_median: {stats['true_median']:.3f}",
             f"other_z_median: {stats['other_median']:.3f}",
             f"floor: {table['floor']:.4f}",
             f"exponent: {EXPONENT}",
             f"z: {numbers(table['z'])}",
             f"log_likelihood_ratio: {numbers(table['llr'])}"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, default=Path("models"), help="directory with image.onnx and map.onnx")
    parser.add_argument("--out", type=Path, help="table to write (default MODELS/likelihood.yaml)")
    parser.add_argument("--figure", type=Path, default=REPO_ROOT / "docs" / "likelihood_reliability.png")
    parser.add_argument("--cache", type=Path, default=REPO_ROOT / "out" / "calibrate",
                        help="the training area and its grid (rebuilt per map model)")
    parser.add_argument("--samples", type=int, default=3000, help="random views")
    parser.add_argument("--spacing", type=float, default=DEFAULT_SPACING_M,
                        help="grid spacing in metres the table is fitted through (default: train.grid's); "
                             "the grid's interpolation error is part of z")
    parser.add_argument("--seed", type=int, default=14)
    args = parser.parse_args(argv)
    for name in ("image.onnx", "map.onnx"):
        if not (args.models / name).is_file():
            print(f"calibrate: {args.models / name} not found", file=sys.stderr)
            return 2
    if args.samples < 100:
        print("calibrate: --samples must be at least 100", file=sys.stderr)
        return 2
    start = time.monotonic()
    area_dir, grid = ensure_area_and_grid(args.models, args.cache, args.spacing)
    d = sample_distances(area_dir, grid, args.models, args.samples, args.seed)
    z_max = 2 * d["radius"]
    fit_side = d["x"] < d["split_x"]
    split = {}
    for name, side in (("fit", fit_side), ("check", ~fit_side)):
        split[name] = {key: d[key][side & np.isfinite(d[key])] for key in ("true", *OTHERS)}
        split[name]["radius"] = d["radius"]
    others = lambda part: np.concatenate([part[key] for key in OTHERS])  # noqa: E731
    table = fit_llr(split["fit"]["true"], others(split["fit"]), z_max)
    rows = reliability(table, split["check"]["true"], others(split["check"]))
    plot(table, split["fit"], split["check"], rows, args.figure)
    stats = {"samples": args.samples, "true_median": float(np.median(split["fit"]["true"])),
             "other_median": float(np.median(others(split["fit"])))}
    out = args.out or args.models / "likelihood.yaml"
    write_text(out, table_text(table, args.models, stats))
    print(f"calibrate: {out} ({len(table['z'])} knots, floor {table['floor']:.2f}); z medians: "
          + ", ".join(f"{key} {np.median(split['check'][key]):.1f}" for key in ("true", *OTHERS))
          + f" (check tiles); reliability: " + ", ".join(f"{r['predicted']:.2f}→{r['observed']:.2f}" for r in rows)
          + f"; {time.monotonic() - start:.0f} s")
    print(yaml.safe_dump({"reliability": rows}, sort_keys=False), end="")
    return 0
