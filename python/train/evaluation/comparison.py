"""The second paper's methods against the first's on the same flights (issue 7).

    python -m train.evaluate compare --config python/train/configs/eval/second_paper.yaml \\
        --out out/eval/second_paper [--publish docs/results/second_paper]

A comparison config names a base evaluation (an eval config's keys: areas, trajectories, lengths,
seed; python/train/configs/eval/*.yaml, docs/evaluation.md) and the node's measurement kinds and
odometries to cross, with optional node flags per measurement kind (``measurement_args``: e.g.
a sharpness calibrated for that model, docs/second_paper.md). Every measurement × odometry pair is one run of the harness
(train.flights) under OUT/<measurement>_<odometry>, with the same seed and so the same
trajectories; each run's generated eval config is saved there (eval.yaml) beside its
summary. Runs resume where they stopped. The table (OUT/comparison.md, .json) has one row per
pair: converged fraction, steps to converge, position and yaw RMSE, ms per step.
"""
from __future__ import annotations

import argparse
import copy
import json
import shutil
import sys
from pathlib import Path

import yaml

from ..core.atomic import atomic_path, write_text
from .flights import command as flights_command

MEASUREMENTS = ("embedding", "brief", "terrain-counts", "object-counts")
ODOMETRIES = ("homography", "flow")
DESCRIPTIONS = {
    "embedding": "paper 1: image/map embedding, descriptor grid",
    "brief": "paper 2 eqs. 1–2: BRIEF on terrain class probabilities",
    "terrain-counts": "paper 2 eqs. 3–6: terrain class sums (SSE)",
    "object-counts": "paper 2 eqs. 3–6: detected buildings (SSE)",
    "homography": "ORB matching + RANSAC homography",
    "flow": "ORB + pyramidal Lucas–Kanade",
}
COLUMNS = [  # (summary key, header, digits)
    ("trajectories", "trajectories", 0),
    ("locked_percent", "locked (%)", 1),
    ("median_rmse_locked_m", "median RMSE after lock (m)", 1),
    ("median_yaw_rmse_locked_deg", "median yaw RMSE after lock (°)", 1),
    ("converged_percent", "converged < 95 m (%)", 1),
    ("within_200_percent", "within 200 steps (%)", 1),
    ("stays_converged_percent", "stays converged (%)", 1),
    ("median_converged_step", "median steps to converge", 0),
    ("median_rmse_m", "median RMSE, converged (m)", 1),
    ("median_yaw_rmse_deg", "median yaw RMSE, converged (°)", 1),
    ("median_final_error_m", "median final error, all (m)", 1),
    ("odometry_failure_percent", "odometry failures (%)", 1),
    ("mean_step_ms", "ms/step", 1),
]


class ComparisonError(ValueError):
    pass


def load_comparison_config(path: Path) -> dict:
    try:
        config = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ComparisonError(f"{path}: cannot read the comparison config ({str(error).splitlines()[0]})") from None
    if not isinstance(config, dict) or set(config) - {"name", "base", "measurements", "odometry", "measurement_args"}:
        raise ComparisonError(f"{path}: a comparison config has name, base, measurements, odometry and measurement_args")
    for key, known in (("measurements", MEASUREMENTS), ("odometry", ODOMETRIES)):
        values = config.get(key)
        if not values or not isinstance(values, list) or set(values) - set(known):
            raise ComparisonError(f"{path}: {key} must be a list drawn from {', '.join(known)}")
    if not isinstance(config.get("base"), dict):
        raise ComparisonError(f"{path}: base must be an eval config mapping")
    if "node_args" in config["base"] and any(a in ("--measurement", "--odometry") for a in config["base"]["node_args"]):
        raise ComparisonError(f"{path}: base node_args must not choose --measurement or --odometry")
    extra = config.setdefault("measurement_args", {})
    if not isinstance(extra, dict) or set(extra) - set(config["measurements"]) or \
            not all(isinstance(v, list) for v in extra.values()):
        raise ComparisonError(f"{path}: measurement_args maps measurement kinds of this comparison to lists of node flags")
    config.setdefault("name", Path(path).stem)
    return config


def run_config(config: dict, measurement: str, odometry: str) -> dict:
    """The eval config of one pair: the base with the node's kinds chosen (and, for the second
    paper's kinds, each area's terrain map)."""
    run = copy.deepcopy(config["base"])
    run["name"] = f"{config['name']}_{measurement}_{odometry}"
    run["node_args"] = [*run.get("node_args", []), "--measurement", measurement, "--odometry", odometry,
                        *map(str, config["measurement_args"].get(measurement, []))]
    run["terrain_map"] = measurement != "embedding"
    return run


def run_name(measurement: str, odometry: str) -> str:
    return f"{measurement}_{odometry}"


def comparison_rows(config: dict, out: Path) -> list[dict]:
    rows = []
    for measurement in config["measurements"]:
        for odometry in config["odometry"]:
            summary_path = out / run_name(measurement, odometry) / "summary.json"
            if not summary_path.is_file():
                continue
            overall = json.loads(summary_path.read_text())["overall"]
            rows.append({"measurement": measurement, "odometry": odometry,
                         **{key: overall.get(key) for key, _, _ in COLUMNS}})
    return rows


def markdown(rows: list[dict]) -> str:
    def cell(value, digits):
        if value is None:
            return "–"
        return f"{value:.{digits}f}" if isinstance(value, float) else str(value)

    header = "| measurement | odometry | " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    lines = [header, "|" + "---|" * (len(COLUMNS) + 2)]
    for row in rows:
        lines.append(f"| {row['measurement']} | {row['odometry']} | "
                     + " | ".join(cell(row[key], digits) for key, _, digits in COLUMNS) + " |")
    legend = [f"- **{name}**: {DESCRIPTIONS[name]}" for name in [*MEASUREMENTS, *ODOMETRIES]
              if any(name in (r["measurement"], r["odometry"]) for r in rows)]
    return "\n".join(lines + [""] + legend) + "\n"


def compare(config: dict, out: Path, workers: int | None, limit: int | None, progress: bool) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "comparison.yaml", yaml.safe_dump(config, sort_keys=False))
    for measurement in config["measurements"]:
        for odometry in config["odometry"]:
            run_dir = out / run_name(measurement, odometry)
            run_dir.mkdir(exist_ok=True)
            eval_path = run_dir / "eval.yaml"
            write_text(eval_path, yaml.safe_dump(run_config(config, measurement, odometry), sort_keys=False))
            print(f"compare: {measurement} × {odometry} → {run_dir}", file=sys.stderr)
            parser = argparse.ArgumentParser()
            flights_command.add_arguments(parser)
            arguments = ["--config", str(eval_path), "--out", str(run_dir)]
            if workers:
                arguments += ["--workers", str(workers)]
            if limit:
                arguments += ["--limit", str(limit)]
            if not progress:
                arguments.append("--no-progress")
            status = flights_command.run(parser.parse_args(arguments))
            if status != 0:
                raise ComparisonError(f"the {measurement} × {odometry} run failed (exit {status}); see above")
    rows = comparison_rows(config, out)
    write_text(out / "comparison.json", json.dumps({"name": config["name"], "rows": rows}, indent=1) + "\n")
    write_text(out / "comparison.md", f"# Comparison `{config['name']}`\n\n" + markdown(rows))
    return rows


def publish(out: Path, target: Path) -> None:
    target.mkdir(parents=True, exist_ok=True)
    for name in ("comparison.md", "comparison.json", "comparison.yaml"):
        with atomic_path(target / name) as tmp:
            shutil.copyfile(out / name, tmp)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", required=True, type=Path, help="comparison config (configs/eval/second_paper.yaml)")
    parser.add_argument("--out", required=True, type=Path, help="output directory (resumable)")
    parser.add_argument("--workers", type=int, default=None, help="parallel trajectories (default: the base's)")
    parser.add_argument("--limit", type=int, default=None, help="only the first N trajectories of each area")
    parser.add_argument("--publish", type=Path, default=None, help="copy the table here (e.g. docs/results/second_paper)")
    parser.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    try:
        config = load_comparison_config(args.config)
        rows = compare(config, args.out.resolve(), args.workers, args.limit, not args.no_progress)
        print(markdown(rows))
        if args.publish:
            publish(args.out.resolve(), args.publish)
    except (OSError, ValueError) as error:
        print(f"train.comparison: {error}", file=sys.stderr)
        return 1
    return 0
