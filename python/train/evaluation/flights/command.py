"""Evaluation harness: the paper's experiment (paper 1, §V.C–VI) on patchwork areas of real imagery.

    python -m train.evaluate flights --config python/train/configs/eval/paper.yaml --out out/eval/paper
    python -m train.flights --config ... --out ...              (the same)
    make evaluate                                               (the same, the paper config)

For every area of the config (an area spec, python -m train.area) and every appearance variant of
it (train.appearance), N trajectories with deterministic seeds are simulated (train.simulate:
lengths U(1, 7) km, about 4 km on average), written as LCM logs of aerloc.image_t frames and run
through `aerloc_node --log-in/--log-out` offline, in parallel over the cores. Each trajectory's
result (metrics JSON + tracks .npz) is written atomically under OUT/trajectories/, so a restarted
run skips the finished ones. At the end (or with --report-only) the results are summarised:
OUT/summary.json, OUT/summary.md (the table beside the paper's numbers and the issue's targets)
and the figures of the paper's Fig. 5 (OUT/*.png). --publish DIR copies the table and figures
(small) to DIR, e.g. docs/results.

Beside the paper's metrics, the harness reports per stage, so a shortfall can be located:
- odometry: visual odometry alone from the true start (final error, drift per distance,
  failures reported by the node);
- embedding: every k-th frame, the image branch's descriptor is compared with every grid entry
  of the area (all nodes, all orientations); the share of entries nearer than the truth's
  interpolated descriptor is the truth's rank (0 = best, 0.5 = chance);
- filter: convergence step, RMSE after it, and how often it loses track again.

Areas and grids are built once and cached (config `cache`, default out/eval/cache): areas keyed by
the spec's hash, grids by the map model's hash. The models are copied into OUT/models at the
first run so that a resumed run uses the same ones even if models/ changed meanwhile.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from ...core.atomic import atomic_path, write_text
from ...grid.format import read_grid
from .figures import plot_figures, plot_variant_examples
from .config import ConfigError, load_eval_config, select_variants, variant_count
from .plan import file_hash, prepare
from .summary import summarise_results
from .tables import confidence_table, markdown_table, stage_table
from .worker import run_jobs


def report(config: dict, jobs: list[dict], out: Path, log=print) -> dict:
    summary = summarise_results(config, jobs)
    runs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()] if (out / "runs.jsonl").is_file() else []
    summary["wall_s"] = round(sum(r["wall_s"] for r in runs), 1)  # over every invocation that ran trajectories
    summary["invocations"] = len(runs)
    done = [json.loads(Path(j["result"]).read_text()) for j in jobs if Path(j["result"]).is_file()]
    summary["trajectory_compute_s"] = round(sum(r.get("total_s", 0) for r in done), 1)
    summary["models"] = {name: file_hash(out / "models" / name)
                         for name in ("image.onnx", "map.onnx", "terrain.onnx", "detector.onnx")
                         if (out / "models" / name).is_file()}
    summary["node_sha256"] = file_hash(out / "bin" / "aerloc_node") if (out / "bin" / "aerloc_node").is_file() else None
    grids = sorted({job["grid"] for job in jobs})
    summary["grids"] = {}
    for g in grids:
        if Path(g).is_file():
            header = read_grid(g)
            summary["grids"][Path(g).name] = {"bytes": Path(g).stat().st_size, "spacing_m": header.spacing,
                                              "orientations": header.orientations,
                                              "nodes": [header.width, header.height]}
    figures = plot_figures(config, jobs, out)
    example = plot_variant_examples(config, jobs, out)
    if example:
        figures.append(example)
    summary["figures"] = [p.name for p in figures]
    write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    text = (f"# Evaluation `{config['name']}`: {summary['done']}/{summary['planned']} trajectories\n\n"
            f"Wall time {summary['wall_s'] / 60:.1f} min over {summary['invocations']} run(s), "
            f"{config['workers']} workers; {summary['trajectory_compute_s'] / 60:.1f} min of trajectory compute.\n\n"
            + markdown_table(summary) + "\n## Per stage\n\n" + stage_table(summary)
            + "\n## Confidence: the node's converged flag\n\n" + confidence_table(summary))
    write_text(out / "summary.md", text)
    log(text)
    return summary


def publish(out: Path, target: Path) -> None:
    target.mkdir(parents=True, exist_ok=True)
    summary = json.loads((out / "summary.json").read_text())
    for name in ["summary.json", "summary.md", "config.yaml", *summary["figures"]]:
        with atomic_path(target / name) as tmp:
            shutil.copyfile(out / name, tmp)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", required=True, type=Path, help="eval config (python/train/configs/eval/*.yaml)")
    parser.add_argument("--out", required=True, type=Path, help="output directory (resumable)")
    parser.add_argument("--workers", type=int, default=None, help="parallel trajectories (default: the config's)")
    parser.add_argument("--limit", type=int, default=None, help="only the first N trajectories of each area/variant")
    parser.add_argument("--areas", default=None, help="comma-separated subset of the config's areas (staged runs)")
    parser.add_argument("--variants", default=None,
                        help="comma-separated subset of the variants, \"none\" for the base imagery (staged runs)")
    parser.add_argument("--report-only", action="store_true", help="summarise the finished trajectories, run nothing")
    parser.add_argument("--publish", type=Path, default=None, help="copy the table and figures here (e.g. docs/results)")
    parser.add_argument("--node", default=None, help="aerloc_node to snapshot (default: the config's node)")
    parser.add_argument("--node-args", default=None,
                        help="extra node flags appended to the config's, e.g. \"--recovery-alpha-slow 0.001\"")
    parser.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    started = time.monotonic()
    try:
        if not args.config.is_file():
            raise ConfigError(f"no eval config: {args.config}")
        config = load_eval_config(args.config)
        if args.limit is not None:
            if args.limit < 1:
                raise ConfigError("--limit must be ≥ 1")
            for area in config["areas"]:
                area["trajectories"] = min(area["trajectories"], args.limit)
                area["variants"] = {k: (min(variant_count(v), args.limit) if not isinstance(v, dict)
                                        else {**v, "trajectories": min(variant_count(v), args.limit)})
                                    for k, v in area["variants"].items()}
        if args.node:
            config["node"] = str(Path(args.node).resolve())  # relative to the current directory
        if args.node_args:
            config["node_args"] = [*config["node_args"], *args.node_args.split()]
        if args.areas:
            wanted = args.areas.split(",")
            unknown = sorted(set(wanted) - {area["name"] for area in config["areas"]})
            if unknown:
                raise ConfigError(f"--areas: not in the config: {', '.join(unknown)}")
            config["areas"] = [area for area in config["areas"] if area["name"] in wanted]
        if args.variants:
            select_variants(config, args.variants.split(","))
        out = args.out.resolve()
        jobs = prepare(config, out, log=lambda m: print(m, file=sys.stderr))
        if not args.report_only:
            workers = args.workers or config["workers"]
            results = run_jobs(jobs, workers, progress=not args.no_progress)
            failures = [r for r in results if "error" in r]
            for failure in failures[:5]:
                print(f"flights: {failure['id']}: {failure['error']}", file=sys.stderr)
            # One line per invocation (the table's wall time), rewritten whole so a cut never leaves half a line.
            runs = out / "runs.jsonl"
            line = json.dumps({"finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                               "trajectories_run": len(results), "failed": len(failures), "workers": workers,
                               "wall_s": round(time.monotonic() - started, 1)})
            write_text(runs, (runs.read_text() if runs.is_file() else "") + line + "\n")
        report(config, jobs, out, log=lambda m: print(m))
        if args.publish:
            publish(out, args.publish)
    except (OSError, ValueError, KeyError, RuntimeError) as error:
        print(f"train.flights: {error}", file=sys.stderr)
        return 1
    return 0

