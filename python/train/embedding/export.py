"""Export a trained run's two branches to ONNX (docs/conventions.md, "ONNX models").

    python -m train.export --run ../runs/skeleton [--out ../models]
    python -m train.export --run ../runs/detector     (a detector run: models/detector.onnx, .yaml)
    python -m train.export --run ../runs/terrain      (a terrain run: models/terrain.onnx, .yaml)

Writes image.onnx (input ``image``), map.onnx (input ``map``): float32 N×3×S×S raw 0–255 RGB,
output ``descriptor`` N×16, and model.yaml. Before a file takes its final name, torch and
onnxruntime must agree on real val crops within --tolerance; otherwise nothing is written.

map.onnx is the branch descriptor grids are built with: int8, quantised from the float branch
with the map crops of --calibration-places TRAINING places (train.embedding.quantise), which
then moves the distance z on the val crops by a median of at most --int8-tolerance. The float
branch ships beside it as map_fp32.onnx (the trained network: a warm start reads it,
train.embedding.from_export). --calibration-places 0 exports the float branch as map.onnx.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
import onnxruntime
import torch
import yaml

from ..core.atomic import write_text
from ..core.config import CONFIG_NAME, REPO_ROOT
from ..detection import export as detector_export
from ..terrain import export as terrain_export
from ..training.onnx_io import ExportError, export_branch, load_run, sha256, weights_version
from .data import TileStore, evaluation_poses, render_poses
from .model import EmbeddingModel
from .quantise import FORMAT as INT8_FORMAT, distance_change, quantise_branch
from .quarter_turn import METADATA_KEY as QUARTER_TURNS_KEY, QuarterTurns

BRANCHES = {"image": "image.onnx", "map": "map.onnx"}
MAP_FP32 = "map_fp32.onnx"
MODEL_YAML = "model.yaml"
CALIBRATION_SEED = 1


def branch_metadata(branch_name: str, config: dict, version: str) -> dict[str, str]:
    """The preprocessing contract stored in each ONNX file (docs/model_format.md)."""
    data, model = config["data"], config["model"]
    return {
        "aerloc.branch": branch_name,
        "aerloc.input_px": str(data["input_px"]),
        "aerloc.channel_order": "RGB",
        "aerloc.input_range": "0-255",
        "aerloc.mean": ",".join(f"{v:g}" for v in model[branch_name]["mean"]),
        "aerloc.std": ",".join(f"{v:g}" for v in model[branch_name]["std"]),
        "aerloc.footprint_m": f"{data['footprint_m']:g}",
        "aerloc.metres_per_pixel": f"{data['footprint_m'] / data['input_px']:g}",
        "aerloc.embedding_dim": str(model["embedding_dim"]),
        "aerloc.radius": f"{model['radius']:g}",
        "aerloc.model_version": version,
    } | quarter_turn_metadata(branch_name, config)


def quarter_turn_metadata(branch_name: str, config: dict) -> dict[str, str]:
    """``aerloc.quarter_turns`` for a branch whose descriptors turn with the crop (the grid
    describes a quarter of its orientations and turns the rest: train.grid.build)."""
    turns = QuarterTurns.from_config(config["model"][branch_name].get("quarter_turns"),
                                     config["model"]["embedding_dim"])
    return {QUARTER_TURNS_KEY: turns.metadata()} if turns else {}


def onnx_descriptors(path: Path, input_name: str, views: torch.Tensor) -> np.ndarray:
    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return session.run(["descriptor"], {input_name: views.numpy().astype(np.float32)})[0]


def parity_error(branch: torch.nn.Module, path: Path, input_name: str,
                 views: torch.Tensor) -> float:
    """Largest |torch − onnxruntime| over the descriptors of ``views``."""
    with torch.no_grad():
        expected = branch(views).numpy()
    return float(np.abs(onnx_descriptors(path, input_name, views) - expected).max())


def place_views(config: dict, split: str, count: int, seed: int, tiles: int | None = None):
    """Real (aerial, map) crops at ``count`` places of ``split``'s tiles."""
    store = TileStore.from_config(config, split, tiles)
    poses = evaluation_poses(store, count, config["data"]["footprint_m"], seed)
    return render_poses(store, poses, config["data"]["input_px"])


def parity_views(config: dict, count: int = 32, seed: int = 1, val_tiles: int | None = None):
    """Real (aerial, map) crops from val tiles for the parity checks."""
    return place_views(config, "val", count, seed, val_tiles)


def calibration_maps(config: dict, places: int, train_tiles: int | None = None) -> torch.Tensor:
    """The map crops the int8 branch's activation ranges come from: training places only."""
    return place_views(config, "train", places, CALIBRATION_SEED, train_tiles)[1]


def export_models(model: EmbeddingModel, config: dict, out_dir: Path, views: dict,
                  tolerance: float = 1e-4, trained_steps: int | None = None,
                  map_calibration: torch.Tensor | None = None, int8_tolerance: float = 0.5) -> dict:
    """Export both branches into ``out_dir``; ``views`` maps branch name → (N, 3, S, S) real
    crops for the parity checks. With ``map_calibration`` (train map crops) map.onnx is the int8
    branch and the float one is map_fp32.onnx. Files are written under temporary names and
    renamed only after every check passes, so a failure leaves no file under a final name."""
    out_dir.mkdir(parents=True, exist_ok=True)
    model = model.eval().to(memory_format=torch.contiguous_format)
    input_px = config["data"]["input_px"]
    version = weights_version(model)
    final = {"map": BRANCHES["map"], "image": BRANCHES["image"]}
    if map_calibration is not None:
        final = {"map_fp32": MAP_FP32, "map_int8": BRANCHES["map"], "image": BRANCHES["image"]}
    tmp_paths = {key: out_dir / f".{filename}.tmp{os.getpid()}" for key, filename in final.items()}
    errors, int8 = {}, None
    try:
        # The map branch first: the image branch records the SHA-256 of the map file grids are
        # built with, which a grid also stores, so the node can refuse a grid of another model.
        float_map = tmp_paths["map_fp32" if map_calibration is not None else "map"]
        for name, tmp in (("map", float_map), ("image", tmp_paths["image"])):
            branch = getattr(model, name)
            metadata = branch_metadata(name, config, version)
            if name == "image":
                metadata["aerloc.map_model_sha256"] = sha256(tmp_paths.get("map_int8", float_map))
            export_branch(branch, name, input_px, tmp, metadata)
            errors[name] = parity_error(branch, tmp, name, views[name])
            if not errors[name] <= tolerance:
                raise ExportError(f"{name} branch: torch vs onnxruntime max abs diff "
                                  f"{errors[name]:.3g} > {tolerance:g}")
            if name == "map" and map_calibration is not None:
                quantise_branch(float_map, tmp_paths["map_int8"], "map", map_calibration)
        if map_calibration is not None:
            with torch.no_grad():
                image_descriptors = model.image(views["image"]).numpy()
            int8 = distance_change(image_descriptors, *(onnx_descriptors(path, "map", views["map"])
                                                        for path in (float_map, tmp_paths["map_int8"])))
            if not int8["dz_median"] <= int8_tolerance:
                raise ExportError(f"int8 map branch: median |Δz| {int8['dz_median']:.3g} on the val "
                                  f"crops > {int8_tolerance:g}")
        for key, filename in final.items():
            os.replace(tmp_paths[key], out_dir / filename)
        if map_calibration is None:
            # A float file left by an earlier int8 export would no longer be this map.onnx's.
            (out_dir / MAP_FP32).unlink(missing_ok=True)
    finally:
        for tmp in tmp_paths.values():
            tmp.unlink(missing_ok=True)
    onnx_card = {name: {"file": filename, "input": name, "output": "descriptor",
                        "sha256": sha256(out_dir / filename), "parity_max_abs_diff": errors[name]}
                 for name, filename in BRANCHES.items()}
    if int8 is not None:
        onnx_card["map"]["quantised"] = INT8_FORMAT | {
            "from": MAP_FP32, "from_sha256": sha256(out_dir / MAP_FP32),
            "calibration": f"map crops of {len(map_calibration)} train places (seed {CALIBRATION_SEED})",
            "val_crops": len(views["map"])} | int8
    card = {
        "input_px": input_px,
        "footprint_m": config["data"]["footprint_m"],
        "gsd_m": config["data"]["footprint_m"] / input_px,
        "radius": config["model"]["radius"],
        "embedding_dim": config["model"]["embedding_dim"],
        "trained_steps": trained_steps,
        "model_version": version,
        "onnx": onnx_card,
        "training_config": config,
    }
    write_text(out_dir / MODEL_YAML, yaml.safe_dump(card, sort_keys=False))
    return card


def run_task(run_dir: Path) -> str:
    """The ``task`` a run directory's config names (``embedding`` when it names none)."""
    path = run_dir / CONFIG_NAME
    raw = yaml.safe_load(path.read_text()) if path.is_file() else None
    return (raw or {}).get("task", "embedding")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", required=True, type=Path, help="training run directory")
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "models")
    parser.add_argument("--tolerance", type=float, default=1e-4,
                        help="max abs descriptor difference torch vs onnxruntime")
    parser.add_argument("--parity-crops", type=int, default=32)
    parser.add_argument("--calibration-places", type=int, default=256,
                        help="train places whose map crops calibrate the int8 map branch (0: float map.onnx)")
    parser.add_argument("--int8-tolerance", type=float, default=0.5,
                        help="max median |Δz| of the int8 map branch on the val parity crops")
    args = parser.parse_args(argv)
    if args.calibration_places < 0:
        raise SystemExit(f"export: error: --calibration-places must be ≥ 0, got {args.calibration_places}")
    torch.set_num_threads(2)
    if run_task(args.run) == "detector":
        try:
            card = detector_export.export_run(args.run, args.out, args.tolerance, parity_crops=args.parity_crops)
        except ExportError as error:
            raise SystemExit(f"export: error: {error}")
        parity = ", ".join(f"{k} {v:.2e}" for k, v in card["parity_max_abs_diff"].items())
        print(f"{args.out / card['file']}: parity {parity}, threshold "
              f"{card['detection_threshold']:g}, sha256 {card['sha256'][:16]}…")
        return
    if run_task(args.run) == "terrain":
        try:
            card = terrain_export.export_run(args.run, args.out, args.tolerance, args.parity_crops)
        except ExportError as error:
            raise SystemExit(f"export: error: {error}")
        print(f"{args.out / card['file']}: parity {card['parity_max_abs_diff']:.2e}, "
              f"sha256 {card['sha256'][:16]}…")
        return
    try:
        config, model, steps = load_run(args.run)
        images, maps = parity_views(config, args.parity_crops)
        calibration = calibration_maps(config, args.calibration_places) if args.calibration_places else None
        card = export_models(model, config, args.out, {"image": images, "map": maps},
                             args.tolerance, steps, calibration, args.int8_tolerance)
    except ExportError as error:
        raise SystemExit(f"export: error: {error}")
    for name, info in card["onnx"].items():
        print(f"{args.out / info['file']}: parity {info['parity_max_abs_diff']:.2e}, "
              f"sha256 {info['sha256'][:16]}…")
        if "quantised" in info:
            q = info["quantised"]
            print(f"  int8 from {q['from']}: |Δz| on {q['val_crops']} val crops median {q['dz_median']:.3f}, "
                  f"max {q['dz_max']:.3f}")
