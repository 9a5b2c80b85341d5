"""Export of a trained detector: threshold chosen on the tune tiles, detector.onnx and its card
(docs/model_format.md, "Object detector"), and its evaluation through onnxruntime."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime
import torch
import yaml

from ..core.atomic import atomic_path
from ..core.config import merge
from ..embedding.data import evaluation_poses, render_poses
from ..terrain import classes as map_classes
from ..training.onnx_io import (ExportError, dense_model_metadata, export_branch, load_run, read_metadata,
                                sha256, weights_version)
from .data import BuildingStore
from .network import Detector, OBJECT_CLASSES, STRIDE
from .task import DEFAULTS, TASK, THRESHOLDS, best_threshold, evaluate


# --- export ---------------------------------------------------------------------------------

ONNX_NAME, CARD_NAME = "detector.onnx", "detector.yaml"
OUTPUTS = ("heatmap", "box")


def metadata(config: dict, version: str, threshold: float) -> dict[str, str]:
    """The contract of docs/model_format.md ("Object detector"), plus the object definition
    the labels used, so the map side can count the same objects."""
    data, model, det = config["data"], config["model"], config["detector"]
    return {**dense_model_metadata("detector", data["input_px"], data["footprint_m"] / data["input_px"],
                                   model["mean"], model["std"], STRIDE, version),
            "aerloc.object_classes": ",".join(OBJECT_CLASSES),
            "aerloc.detection_threshold": f"{threshold:g}",
            "aerloc.object_min_area_m2": f"{det['min_area_m2']:g}",
            "aerloc.object_max_area_m2": f"{det['max_area_m2']:g}"}


def onnx_predict(path: Path):
    """``images → (heatmap, box)`` through onnxruntime."""
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = torch.get_num_threads()  # the caller's thread budget
    session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    return lambda images: session.run(list(OUTPUTS), {"image": np.asarray(images, np.float32)})


def torch_predict(model: Detector):
    def predict(images):
        with torch.no_grad():
            return [v.numpy() for v in model(torch.as_tensor(images))]
    return predict


def export_detector(model: Detector, config: dict, out_dir: Path, views: torch.Tensor,
                    threshold: dict, tolerance: float = 1e-4,
                    trained_steps: int | None = None) -> dict:
    """Write ``detector.onnx`` (input ``image``, outputs ``heatmap`` and ``box``) and its card
    ``detector.yaml`` into ``out_dir``. ``threshold``: the chosen row of :func:`evaluate` (on
    the tune tiles). The ONNX file takes its final name only once torch and onnxruntime agree
    on ``views`` within ``tolerance`` for both outputs."""
    out_dir.mkdir(parents=True, exist_ok=True)
    model = model.eval()
    version = weights_version(model)
    target = out_dir / ONNX_NAME
    with atomic_path(target) as tmp:
        export_branch(model, "image", config["data"]["input_px"], tmp,
                      metadata(config, version, threshold["threshold"]), OUTPUTS)
        expected = torch_predict(model)(views)
        got = onnx_predict(tmp)(views.numpy())
        errors = {name: float(np.abs(g - e).max()) for name, g, e in zip(OUTPUTS, got, expected)}
        for name, error in errors.items():
            if not error <= tolerance:
                raise ExportError(f"{name}: torch vs onnxruntime max abs diff {error:.3g} > "
                                  f"{tolerance:g}")
    card = {
        "kind": "detector",
        "file": ONNX_NAME,
        "input": "image",
        "outputs": list(OUTPUTS),
        "object_classes": list(OBJECT_CLASSES),
        "input_px": config["data"]["input_px"],
        "footprint_m": config["data"]["footprint_m"],
        "metres_per_pixel": config["data"]["footprint_m"] / config["data"]["input_px"],
        "output_stride_px": STRIDE,
        "detection_threshold": threshold["threshold"],
        "threshold_choice": {"on": f"last {config['detector']['tune_tiles']} train tiles "
                                   "(never trained on)", **threshold},
        "parameters": sum(p.numel() for p in model.parameters()),
        "trained_steps": trained_steps,
        "model_version": version,
        "sha256": sha256(target),
        "parity_max_abs_diff": errors,
        "decoding_sha256": map_classes.decoding_sha256(),
        "training_config": config,
    }
    with atomic_path(out_dir / CARD_NAME) as tmp:
        tmp.write_text(yaml.safe_dump(card, sort_keys=False))
    return card


def choose_threshold(predict, config: dict, crops: int, seed: int) -> dict:
    """The best-F1 row of :func:`evaluate` on the tune tiles (the last train tiles)."""
    store = BuildingStore(config, "train", config["train"]["train_tiles"])
    tune = np.arange(len(store) - config["detector"]["tune_tiles"], len(store))
    return best_threshold(evaluate(predict, store, config, crops, seed, tune))


def export_run(run_dir: Path, out_dir: Path, tolerance: float = 1e-4, tune_crops: int = 1000,
               parity_crops: int = 32, seed: int = 1) -> dict:
    """train.export for a detector run: threshold on the tune tiles, then export."""
    config, model, steps = load_run(run_dir, TASK.name)
    threshold = choose_threshold(torch_predict(model), config, tune_crops, seed)
    store = BuildingStore(config, "val", config["train"]["val_tiles"])
    poses = evaluation_poses(store.tiles, parity_crops, config["data"]["footprint_m"], seed)
    views, _ = render_poses(store.tiles, poses, config["data"]["input_px"])
    return export_detector(model, config, out_dir, views, threshold, tolerance, steps)


def evaluate_models(models_dir: Path, split: str, crops: int, seed: int,
                    tiles: int | None = None) -> dict:
    """Precision/recall/F1 at IoU 0.5 and count errors of ``models_dir/detector.onnx``
    (onnxruntime) on ``crops`` random crops of ``split``, at the exported threshold
    (``summary``) and at every threshold of :data:`THRESHOLDS` (``by_threshold``)."""

    card_path, onnx_path = models_dir / CARD_NAME, models_dir / ONNX_NAME
    for path in (card_path, onnx_path):
        if not path.is_file():
            raise ExportError(f"{path} is missing")
    config = merge(DEFAULTS, yaml.safe_load(card_path.read_text())["training_config"])
    threshold = float(read_metadata(onnx_path)["aerloc.detection_threshold"])
    store = BuildingStore(config, split, tiles)
    thresholds = np.union1d(THRESHOLDS, [threshold])
    # IoU 0.3 as a diagnostic: a box a few pixels off on a 10 m house still counts there
    # (localisation errors vs missed or invented buildings).
    result = evaluate(onnx_predict(onnx_path), store, config, crops, seed, thresholds=thresholds,
                      ious=(0.5, 0.3))
    by_iou = result.pop("by_iou")
    summary = {f"iou_{iou:g}": next(row for row in rows if row["threshold"] == threshold)
               for iou, rows in by_iou.items()}
    return {"split": split, "model": str(onnx_path), "sha256": sha256(onnx_path),
            **{k: v for k, v in result.items() if k != "by_threshold"},
            "summary": summary["iou_0.5"], "summary_iou_0.3": summary["iou_0.3"],
            "by_threshold": result["by_threshold"]}
