"""Export of a trained terrain classifier (terrain.onnx and its card) and its evaluation through
onnxruntime: patch accuracy and dense accuracy of whole crops against the decoded map."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime
import torch
import yaml

from ..core.atomic import atomic_path
from ..core.config import merge
from ..training.onnx_io import (ExportError, dense_model_metadata, export_branch, load_run, sha256,
                                weights_version)
from .classes import CLASSES, decoding_sha256
from .network import TerrainNet, TerrainProbabilities
from .patches import DENSE_PAD_PX, PATCH_PX, STRIDE_PX, block_majority, decoded_tiles, even_patches
from .task import DEFAULTS, TASK, accuracy_summary, confusion_matrix


ONNX_NAME, CARD_NAME, OUTPUT = "terrain.onnx", "terrain.yaml", "probabilities"


def metadata(config: dict, version: str) -> dict[str, str]:
    """The contract of docs/model_format.md ("Terrain classifier")."""
    data, model = config["data"], config["model"]
    return {**dense_model_metadata("terrain", model["input_px"], data["tile_gsd_m"], model["mean"],
                                   model["std"], STRIDE_PX, version),
            "aerloc.classes": ",".join(CLASSES),
            "aerloc.patch_px": str(PATCH_PX)}


def onnx_probabilities(path: Path):
    """``images (N, 3, S, S) 0–255 → probabilities (N, C, S/4, S/4)`` through onnxruntime."""
    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return lambda images: session.run([OUTPUT], {"image": np.asarray(images, np.float32)})[0]


def export_terrain(net: TerrainNet, config: dict, out_dir: Path, crops: torch.Tensor,
                   tolerance: float = 1e-4, trained_steps: int | None = None) -> dict:
    """Write ``terrain.onnx`` (input ``image`` N×3×S×S, output ``probabilities``) and its card
    ``terrain.yaml`` into ``out_dir``. The ONNX file takes its final name only once torch and
    onnxruntime agree on ``crops`` (real val crops) within ``tolerance``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    net = net.eval()
    graph = TerrainProbabilities(net).eval()
    version = weights_version(net)
    target = out_dir / ONNX_NAME
    with atomic_path(target) as tmp:
        export_branch(graph, "image", config["model"]["input_px"], tmp, metadata(config, version),
                      (OUTPUT,))
        with torch.no_grad():
            expected = graph(crops).numpy()
        error = float(np.abs(onnx_probabilities(tmp)(crops.numpy()) - expected).max())
        if not error <= tolerance:
            raise ExportError(f"{OUTPUT}: torch vs onnxruntime max abs diff {error:.3g} > "
                              f"{tolerance:g}")
    input_px = config["model"]["input_px"]
    card = {
        "kind": "terrain",
        "file": ONNX_NAME,
        "input": "image",
        "output": OUTPUT,
        "classes": list(CLASSES),
        "input_px": input_px,
        "output_px": input_px // STRIDE_PX,
        "patch_px": PATCH_PX,
        "output_stride_px": STRIDE_PX,
        "metres_per_pixel": config["data"]["tile_gsd_m"],
        "footprint_m": input_px * config["data"]["tile_gsd_m"],
        "border": f"dense mode zero-pads the normalised input by {DENSE_PAD_PX} px (the mean "
                  "aerial colour): the outer 3 cells of each side see partly padding",
        "parameters": sum(p.numel() for p in net.parameters()),
        "trained_steps": trained_steps,
        "model_version": version,
        "sha256": sha256(target),
        "parity_max_abs_diff": error,
        "decoding_sha256": decoding_sha256(),
        "training_config": config,
    }
    with atomic_path(out_dir / CARD_NAME) as tmp:
        tmp.write_text(yaml.safe_dump(card, sort_keys=False))
    return card


def val_crops(config: dict, count: int, side: int, seed: int, tiles: int | None = None):
    """``count`` seeded random side×side crops of the first ``tiles`` val tiles, spread evenly
    over them: (aerial (N, 3, side, side) float32 0–255, classes (N, side, side) uint8)."""
    data = decoded_tiles(config, "val", tiles)
    rng = np.random.default_rng(seed)
    tile = np.arange(count) % len(data)
    top = rng.integers(0, data.shape[2] - side + 1, count)
    left = rng.integers(0, data.shape[3] - side + 1, count)
    crops = np.stack([data[t, :, r:r + side, c:c + side] for t, r, c in zip(tile, top, left)])
    return torch.from_numpy(crops[:, :3].astype(np.float32)), crops[:, 3]


def export_run(run_dir: Path, out_dir: Path, tolerance: float = 1e-4,
               parity_crops: int = 32, seed: int = 1) -> dict:
    """train.export for a terrain run."""
    config, net, steps = load_run(run_dir, TASK.name)
    crops, _ = val_crops(config, parity_crops, config["model"]["input_px"], seed,
                         config["train"]["val_tiles"])
    return export_terrain(net, config, out_dir, crops, tolerance, steps)


# Patches laid out on a 128 px canvas so that each fills exactly the receptive field of one
# output cell: offsets 0, 28, 56, 84 px are cells 3, 10, 17, 24 (offset = 4·cell − 12).
CANVAS_OFFSETS_PX = (0, 28, 56, 84)


def patch_canvases(patches: torch.Tensor, input_px: int) -> tuple[torch.Tensor, list[int]]:
    """Pack (N, 3, 28, 28) patches 16 to an input_px canvas (N/16 canvases, the rest of each
    canvas zero) so that the dense model classifies each patch exactly as the 28×28 patch
    classifier does; returns (canvases, the output cell index of each offset)."""
    if input_px < CANVAS_OFFSETS_PX[-1] + PATCH_PX:
        raise ValueError(f"a {input_px} px input does not hold 4×4 patches of {PATCH_PX} px")
    per = len(CANVAS_OFFSETS_PX) ** 2
    count = -(-len(patches) // per)
    canvases = torch.zeros(count, 3, input_px, input_px)
    for index in range(len(patches)):
        canvas, slot = divmod(index, per)
        r, c = (CANVAS_OFFSETS_PX[k] for k in divmod(slot, len(CANVAS_OFFSETS_PX)))
        canvases[canvas, :, r:r + PATCH_PX, c:c + PATCH_PX] = patches[index]
    return canvases, [(offset + DENSE_PAD_PX) // STRIDE_PX for offset in CANVAS_OFFSETS_PX]


def canvas_predictions(probabilities: np.ndarray, cells: list[int], count: int) -> np.ndarray:
    """(count,) predicted class of each packed patch from the canvases' dense output."""
    picked = probabilities[:, :, cells][:, :, :, cells]           # (canvases, C, 4, 4)
    return picked.argmax(1).reshape(-1)[:count]


def evaluate_models(models_dir: Path, split: str = "val", per_tile: int = 20, crops: int = 700,
                    seed: int = 2026, tiles: int | None = None, chunk: int = 64) -> dict:
    """Accuracy of ``models_dir/terrain.onnx`` (onnxruntime) on ``split``:

    * ``patches``: ``per_tile`` seeded random 28×28 patches of every tile (the paper's
      per-patch classification; label = majority of the central 4×4 block);
    * ``dense``: ``crops`` whole input_px crops spread evenly over the tiles, every output cell
      against the majority class of its 4×4 block of the decoded map (``interior``: without
      the 3 border cells on each side that see the zero padding)."""
    card_path, onnx_path = models_dir / CARD_NAME, models_dir / ONNX_NAME
    for path in (card_path, onnx_path):
        if not path.is_file():
            raise ExportError(f"{path} is missing")
    config = merge(DEFAULTS, yaml.safe_load(card_path.read_text())["training_config"])
    input_px = config["model"]["input_px"]
    run = onnx_probabilities(onnx_path)
    data = decoded_tiles(config, split, tiles)

    patches, labels = even_patches(data, per_tile, seed)
    canvases, cells = patch_canvases(patches, input_px)
    probabilities = np.concatenate([run(canvases[i:i + chunk].numpy())
                                    for i in range(0, len(canvases), chunk)])
    patch_result = accuracy_summary(confusion_matrix(
        labels.numpy(), canvas_predictions(probabilities, cells, len(patches))))

    rng = np.random.default_rng(seed + 1)
    tile = np.arange(crops) % len(data)
    top = rng.integers(0, data.shape[2] - input_px + 1, crops)
    left = rng.integers(0, data.shape[3] - input_px + 1, crops)
    predicted, truth = [], []
    for start in range(0, crops, chunk):
        window = np.stack([data[t, :, r:r + input_px, c:c + input_px] for t, r, c in
                           zip(tile[start:start + chunk], top[start:start + chunk],
                               left[start:start + chunk])])
        predicted.append(run(window[:, :3].astype(np.float32)).argmax(1))
        truth.append(block_majority(window[:, 3], STRIDE_PX))
    predicted, truth = np.concatenate(predicted), np.concatenate(truth)
    border = DENSE_PAD_PX // STRIDE_PX
    inner = np.s_[:, border:-border, border:-border]
    dense = accuracy_summary(confusion_matrix(truth, predicted))
    dense["interior"] = accuracy_summary(confusion_matrix(truth[inner], predicted[inner]))
    return {"split": split, "tiles": len(data), "seed": seed, "model": str(onnx_path),
            "sha256": sha256(onnx_path), "decoding_sha256": decoding_sha256(),
            "patches": {"count": len(patches), "per_tile": per_tile, **patch_result},
            "dense": {"crops": crops, "input_px": input_px, "cells_per_crop": truth[0].size,
                      **dense},
            "label_frequencies": {name: float(share) for name, share in
                                  zip(CLASSES, np.bincount(labels.numpy(), minlength=len(CLASSES))
                                      / len(labels))},
            "paper_sat6_accuracy": 0.9571}
