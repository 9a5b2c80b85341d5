"""Terrain classification (the second reference paper's SAT6-style CNN; issue 7, docs/terrain.md).

    python -m train.train --config train/configs/terrain.yaml --out ../runs/terrain
    python -m train.export --run ../runs/terrain --out ../models        (models/terrain.onnx)
    python -m train.evaluate terrain --models ../models --out ../models/terrain_val.json

Samples are 28×28-pixel aerial patches of the train tiles at their native ~0.9 m/px (the paper:
28×28 at 1 m/px). The label is the decoded map class (train.map_classes) of the patch's central
stride×stride (4×4 px) block, by majority: that block is exactly the ground one output cell of
the fully convolutional network stands for (cells tile the input in stride×stride blocks), and a
majority over 16 px is robust to the one-pixel rounding of the decoded class boundaries and to
the few pixels of misregistration between the aerial photo and the map. For speed, training
draws the patches as k×k grids at 4 px spacing (one crop of 28 + 4(k − 1) px, ``data.crop_px``)
that the network classifies in one pass with shared computation: 81 patches for about the
cost of 5 separate ones at the default 60 px.

The network (:class:`TerrainNet`) uses only unpadded convolutions and pooling, so its receptive
field is exactly the 28×28 patch and the same weights classify one patch (28×28 in, 1×1 out) or a
whole camera crop at once (S×S in, S/4×S/4 out): cell (a, b) holds the class probabilities of the
patch centred on input pixel ((b + 0.5)·4, (a + 0.5)·4) (docs/model_format.md). For that, the
dense mode zero-pads the normalised input by 12 px, i.e. pixels outside the crop count as the
mean aerial colour: the outermost 3 cells of each border see partly padding.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
import yaml
from torch import nn

from ..core.atomic import atomic_path
from ..core.config import cache_dir, data_root
from ..embedding.data import decode_tile, tile_paths
from ..training.onnx_io import ExportError, dense_model_metadata, export_branch, load_run, sha256, weights_version
from .classes import CLASSES, decode_map, decoding_sha256
from ..training.task import Task

PATCH_PX = 28
STRIDE_PX = 4
# Dense mode: pad so that output cell b is centred on input pixel (b + 0.5)·stride:
# the patch of cell b spans [b·stride + stride/2 − 14, … + 14) = [4b − 12, 4b + 16).
DENSE_PAD_PX = PATCH_PX // 2 - STRIDE_PX // 2

DEFAULTS: dict = {
    "task": "terrain",
    "seed": 0,
    "data": {
        "root": None,            # None: train.config.data_root()
        "cache_dir": None,       # None: REPO_ROOT/build/cache
        "tile_gsd_m": 0.9,       # native resolution of the tiles: patches are cut at it
        "crop_px": 60,           # training crop: a 9×9 grid of 28×28 patches (28 + 4·8 px)
        "batch": 32,             # crops per step
        # Camera-vs-archive augmentation: the 8 flips/rotations by 90° (valid for nadir
        # patches), brightness/contrast/per-channel gains ~ U(1 ± value), pixel noise N(0, σ).
        "brightness": 0.2,
        "contrast": 0.2,
        "channel_gain": 0.08,
        "noise": 3.0,
    },
    "model": {
        "widths": [32, 64, 128],  # conv5 → pool → conv3 → pool → conv5 ("dense") → 1×1
        "dropout": 0.2,
        "input_px": 128,          # the exported model's input side (camera crop)
        # Aerial channel statistics of every 10th train tile (as configs/skeleton.yaml).
        "mean": [0.238, 0.248, 0.223],
        "std": [0.151, 0.144, 0.146],
    },
    "train": {
        "steps": 3000,
        "lr": 2.0e-3,
        "schedule": "cosine",
        "warmup_steps": 100,
        "min_lr_ratio": 0.01,
        "weight_decay": 1.0e-4,
        "bf16": False,
        "channels_last": False,
        "threads": 1,
        "log_every": 10,
        "checkpoint_every": 250,
        "val_every": 250,
        "val_per_tile": 20,       # validation patches per val tile, evenly over the tiles
        "val_tiles": 100,         # the first N val tiles (None: all)
        "train_tiles": None,      # None: all train tiles
        "init_from": None,        # a run to warm-start from (train.train.warm_start)
    },
}


def decoded_tiles(config: dict, split: str, limit: int | None = None) -> np.ndarray:
    """(T, 4, H, W) uint8, memory-mapped: the first ``limit`` (default all) tiles' aerial RGB
    and decoded map classes at full resolution. The whole split is decoded once into the cache
    directory under the decoding table's hash, so a changed table never reuses stale labels."""
    root = data_root(config)
    paths = tile_paths(root, split)
    path = cache_dir(config) / f"terrain_{split}_{decoding_sha256()[:12]}.npy"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        first = decode_tile(paths[0], 1)
        with atomic_path(path) as tmp:
            out = np.lib.format.open_memmap(tmp, "w+", np.uint8, (len(paths), 4, *first.shape[1:]))
            for index, tile_path in enumerate(paths):
                tile = first if index == 0 else decode_tile(tile_path, 1)
                out[index, :3] = tile[:3]
                out[index, 3] = decode_map(np.ascontiguousarray(tile[3:].transpose(1, 2, 0)))
            out.flush()
            del out
    tiles = np.load(path, mmap_mode="r")
    if len(tiles) != len(paths):
        raise RuntimeError(f"{path} holds {len(tiles)} tiles, {root / split} has {len(paths)}; "
                           "delete the stale cache")
    return tiles[:limit]


def block_majority(classes: np.ndarray, block: int, count: int = len(CLASSES)) -> np.ndarray:
    """(…, H/block, W/block): the most frequent class of each block×block block of the
    (…, H, W) class arrays (ties: the lower class index)."""
    *lead, height, width = classes.shape
    blocks = classes.reshape(*lead, height // block, block, width // block, block)
    votes = np.stack([(blocks == k).sum(axis=(-3, -1)) for k in range(count)])
    return votes.argmax(0).astype(np.uint8)


def grid_side(crop_px: int) -> int:
    """k: a crop of ``crop_px`` = 28 + 4(k − 1) pixels holds k×k patches at 4 px spacing."""
    k, rest = divmod(crop_px - PATCH_PX, STRIDE_PX)
    if crop_px < PATCH_PX or rest:
        raise ValueError(f"crop_px must be 28 + 4·m (m ≥ 0), got {crop_px}")
    return k + 1


def crop_labels(class_crops: np.ndarray) -> np.ndarray:
    """(N, k, k): the label of each 28×28 patch of (N, S, S) class crops (S = 28 + 4(k − 1)),
    the majority of the patch's central 4×4 block. k = 1 for single patches."""
    k = grid_side(class_crops.shape[-1])
    lo = DENSE_PAD_PX
    return block_majority(class_crops[:, lo:lo + STRIDE_PX * k, lo:lo + STRIDE_PX * k], STRIDE_PX)


def cut_crops(tiles: np.ndarray, tile: np.ndarray, top: np.ndarray, left: np.ndarray,
              side: int = PATCH_PX):
    """(aerial (N, 3, side, side) float32 0–255, labels (N, k, k) int64) of the crops whose
    top-left pixel is (top, left) on ``tile``."""
    crops = np.stack([tiles[t, :, r:r + side, c:c + side] for t, r, c in zip(tile, top, left)])
    return (torch.from_numpy(crops[:, :3].astype(np.float32)),
            torch.from_numpy(crop_labels(crops[:, 3]).astype(np.int64)))


def dihedral(images: torch.Tensor, turns: torch.Tensor, flip: torch.Tensor) -> torch.Tensor:
    """Each (…, H, W) image rotated by turns·90° and then, where ``flip``, mirrored."""
    out = torch.empty_like(images)
    for k in range(4):
        for flipped in (False, True):
            rows = (turns == k) & (flip == flipped)
            view = torch.rot90(images[rows], k, dims=(-2, -1))
            out[rows] = torch.flip(view, dims=(-1,)) if flipped else view
    return out


def augment(crops: torch.Tensor, labels: torch.Tensor, data: dict,
            generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Per crop: one of the 8 flips/rotations by 90° (the label grid turns with it) and a mild
    photometric change (camera vs archive imagery: exposure, contrast, white balance, sensor
    noise), in 0–255."""
    n = len(crops)
    turns = torch.randint(0, 4, (n,), generator=generator)
    flip = torch.rand(n, generator=generator) < 0.5
    out, labels = dihedral(crops, turns, flip), dihedral(labels, turns, flip)

    def factor(spread: float, shape) -> torch.Tensor:
        return 1 + spread * (2 * torch.rand(shape, generator=generator) - 1)

    mean = out.mean(dim=(1, 2, 3), keepdim=True)
    out = (out - mean) * factor(data["contrast"], (n, 1, 1, 1)) + mean
    out = out * factor(data["brightness"], (n, 1, 1, 1)) * factor(data["channel_gain"], (n, 3, 1, 1))
    out = out + data["noise"] * torch.randn(out.shape, generator=generator)
    return out.clamp(0, 255), labels


class PatchSampler:
    """Batches of ``data.batch`` crops (k×k patches each) at uniform random positions of
    uniform random train tiles (natural class frequencies: on train no class is rarer than 1/4
    of the commonest, docs/terrain.md), augmented by :func:`augment`."""

    def __init__(self, tiles: np.ndarray, config: dict, seed: int):
        self.tiles, self.data = tiles, config["data"]
        self.rng = np.random.default_rng(seed)
        self.generator = torch.Generator().manual_seed(seed)

    def sample(self) -> dict:
        n, side, (height, width) = self.data["batch"], self.data["crop_px"], self.tiles.shape[2:]
        tile = self.rng.integers(0, len(self.tiles), n)
        top = self.rng.integers(0, height - side + 1, n)
        left = self.rng.integers(0, width - side + 1, n)
        crops, labels = augment(*cut_crops(self.tiles, tile, top, left, side), self.data,
                                self.generator)
        return {"crops": crops, "labels": labels}

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.generator.set_state(state["generator"])


def even_patches(tiles: np.ndarray, per_tile: int, seed: int):
    """``per_tile`` 28×28 patches at seeded random positions of every tile: (patches (N, 3, 28,
    28), labels (N,))."""
    rng = np.random.default_rng(seed)
    height, width = tiles.shape[2:]
    tile = np.repeat(np.arange(len(tiles)), per_tile)
    top = rng.integers(0, height - PATCH_PX + 1, len(tile))
    left = rng.integers(0, width - PATCH_PX + 1, len(tile))
    patches, labels = cut_crops(tiles, tile, top, left)
    return patches, labels[:, 0, 0]


class TerrainNet(nn.Module):
    """The paper's Fig. 2 CNN made fully convolutional: conv5 → max-pool 2 → conv3 → max-pool 2
    → conv5 (the dense layer over the remaining 5×5) → 1×1 classifier, batch norm and ReLU
    after each convolution, dropout before the classifier. Unpadded, so the receptive field is
    the 28×28 patch; input raw 0–255 RGB, normalised inside."""

    def __init__(self, config: dict, classes: int = len(CLASSES)):
        super().__init__()
        model = config["model"]
        w1, w2, w3 = model["widths"]
        self.register_buffer("mean", torch.tensor(model["mean"]).view(1, 3, 1, 1) * 255)
        self.register_buffer("std", torch.tensor(model["std"]).view(1, 3, 1, 1) * 255)
        self.conv1, self.bn1 = nn.Conv2d(3, w1, 5, bias=False), nn.BatchNorm2d(w1)
        self.conv2, self.bn2 = nn.Conv2d(w1, w2, 3, bias=False), nn.BatchNorm2d(w2)
        self.conv3, self.bn3 = nn.Conv2d(w2, w3, 5, bias=False), nn.BatchNorm2d(w3)
        self.dropout = nn.Dropout(model["dropout"])
        self.classifier = nn.Conv2d(w3, classes, 1)

    def forward(self, image: torch.Tensor, dense: bool = True) -> torch.Tensor:
        """Logits: (N, C, 1, 1) for 28×28 patches with ``dense=False``; (N, C, S/4, S/4) for
        S×S crops with ``dense=True`` (S a multiple of 4)."""
        x = (image - self.mean) / self.std
        pad = DENSE_PAD_PX if dense else 0
        x = F.relu(self.bn1(F.conv2d(x, self.conv1.weight, None, padding=pad)))
        x = F.max_pool2d(x, 2)
        x = F.max_pool2d(F.relu(self.bn2(self.conv2(x))), 2)
        x = F.relu(self.bn3(self.conv3(x)))
        return self.classifier(self.dropout(x))


class TerrainProbabilities(nn.Module):
    """The exported graph: dense class probabilities (softmax over C) of a camera crop."""

    def __init__(self, net: TerrainNet):
        super().__init__()
        self.net = net

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.net(image, dense=True), dim=1)


def confusion_matrix(labels, predictions, classes: int = len(CLASSES)) -> np.ndarray:
    """(C, C) counts: row = true class, column = predicted class."""
    labels, predictions = np.asarray(labels).ravel(), np.asarray(predictions).ravel()
    return np.bincount(labels * classes + predictions,
                       minlength=classes * classes).reshape(classes, classes)


def accuracy_summary(confusion: np.ndarray) -> dict:
    """Overall accuracy, mean per-class accuracy (recall) and per-class recall, precision and
    support from a confusion matrix; a class absent from the truth has recall None."""
    confusion = np.asarray(confusion, np.int64)
    support, predicted = confusion.sum(1), confusion.sum(0)
    diagonal = np.diag(confusion)
    recall = [float(d / s) if s else None for d, s in zip(diagonal, support)]
    precision = [float(d / p) if p else None for d, p in zip(diagonal, predicted)]
    present = [r for r in recall if r is not None]
    return {"accuracy": float(diagonal.sum() / max(1, confusion.sum())),
            "mean_class_accuracy": float(np.mean(present)) if present else 0.0,
            "per_class": {name: {"accuracy": r, "precision": p, "support": int(s)}
                          for name, r, p, s in zip(CLASSES, recall, precision, support)},
            "confusion": confusion.tolist()}


@torch.no_grad()
def predict_patches(net: TerrainNet, patches: torch.Tensor, chunk: int = 1024) -> np.ndarray:
    return torch.cat([net(patches[i:i + chunk], dense=False).argmax(1).flatten()
                      for i in range(0, len(patches), chunk)]).numpy()


class TerrainTask(Task):
    name = "terrain"
    defaults = DEFAULTS
    metrics = {"val_accuracy": "patch accuracy", "val_mean_class_accuracy": "mean class accuracy"}
    metrics_axis = "val accuracy (%)"
    loss_label = "cross-entropy"

    def train_data(self, config: dict) -> np.ndarray:
        return decoded_tiles(config, "train", config["train"]["train_tiles"])

    def build(self, config: dict) -> TerrainNet:
        return TerrainNet(config)

    def sampler(self, data, config, seed) -> PatchSampler:
        return PatchSampler(data, config, seed)

    def samples_per_step(self, config: dict) -> int:
        """Labelled patches per step."""
        return config["data"]["batch"] * grid_side(config["data"]["crop_px"]) ** 2

    def forward(self, net, batch, device, channels_last):
        return net(batch["crops"].to(device), dense=False)

    def loss(self, model, output, batch, device):
        return F.cross_entropy(output.float(), batch["labels"].to(device))

    def validator(self, config: dict):
        tcfg = config["train"]
        patches, labels = even_patches(decoded_tiles(config, "val", tcfg["val_tiles"]),
                                       tcfg["val_per_tile"], config["seed"])

        def validate(model: TerrainNet) -> dict:
            summary = accuracy_summary(confusion_matrix(labels.numpy(), predict_patches(model, patches)))
            return {"val_accuracy": summary["accuracy"],
                    "val_mean_class_accuracy": summary["mean_class_accuracy"]}
        return validate


TASK = TerrainTask()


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
    import onnxruntime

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
    from ..core.config import merge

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
