"""Experiment configuration: a YAML file per run, merged onto :data:`DEFAULTS` and saved beside
the run's outputs so every result can be traced to the exact settings that produced it."""
from __future__ import annotations

import copy
import os
from pathlib import Path

import yaml

from .atomic import write_text

REPO_ROOT = Path(__file__).resolve().parents[3]
CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
CONFIG_NAME = "config.yaml"

# Every key a run may read; a YAML config overrides a subset of them.
DEFAULTS: dict = {
    "seed": 0,
    "data": {
        "root": None,            # None: data_root() (AERLOC_DATA or ../shared/data/pix2pix-maps)
        "cache_dir": None,       # None: REPO_ROOT/build/cache
        "tile_gsd_m": 0.9,       # ground sample distance of the pix2pix tiles
        "downsample": 2,         # tiles are decoded and cached at 1/downsample resolution
        "footprint_m": 115.2,    # ground side of a view (128 px at 0.9 m/px)
        "input_px": 64,          # side of a network input in pixels
        "locations": 32,         # n: random locations per batch (paper §IV.B)
        "views": 2,              # K: augmentations per location
        "shift_m": 30.0,         # positive shift ~ U(-shift, shift) per axis
        "scale_range": [0.707, 1.414],  # footprint scale ~ U(lo, hi): altitude change
        "yaw_jitter_deg": 5.0,   # per-view rotation ~ N(0, jitter) around the location's yaw
        "erasing": {"p": 0.5, "area": [0.02, 0.33], "aspect": [0.3, 3.3]},
        # "Different" locations of a batch come from different tiles: tiles are islands, so
        # two negatives never show the same ground (issue 13). false: the skeleton's sampling.
        "distinct_tiles": True,
        # R map crops per location at the same place turned by other multiples of 45°: the
        # negatives that teach the map branch orientation (the grid stores 16 of them).
        "rotation_negatives": 0,
        # Multiples of 45° always among those R (the rest drawn from the other offsets): v3
        # still retrieved the half turn for 36.6% of images, where every other offset was ≤ 14%.
        "rotation_always": [],
        # S map crops per location at the same orientation, their centre U(shift_negative_m)
        # from the first view's, towards the tile's middle: the negatives that teach position
        # within a block. With a positive shift of ±30 m the embedding matched views 40–70 m
        # off, so a found track slid (docs/results/tracking_2026-12-24); keep shift_m well
        # below the lower bound so that no positive pair lies farther apart than a negative.
        "shift_negatives": 0,
        "shift_negative_m": [50.0, 100.0],
        # Aerial-branch camera-geometry augmentation (train.embedding.camera_residual): what
        # rectification leaves behind, a residual tilt's keystone (roll and pitch each U(±tilt_deg)),
        # re-centred because the shift part is shift_m's, and a leftover radial distortion
        # moving the edge midpoints by U(±edge_distortion) of the half-width, on a view spanning
        # U(fov_deg) of the camera's field (a 115 m view: 60° at 100 m, 22° at 300 m). 5° is
        # wider than an autopilot's attitude error (about 1°; cameras.yaml's attitude_noise_deg).
        "camera_residual": {"enabled": False, "p": 0.5, "tilt_deg": 5.0, "fov_deg": [20.0, 60.0],
                            "edge_distortion": 0.03},
        # Aerial-branch appearance augmentation (train.embedding.photometric); p_*: per-view probability.
        "photometric": {
            "enabled": False,
            "p_colour": 0.6, "gain_log_range": 0.3, "saturation": [0.3, 1.5],
            "p_exposure": 0.5, "exposure_gain": [0.55, 1.6], "exposure_offset": [-30.0, 35.0],
            "gamma": [0.7, 1.4],
            "p_contrast": 0.4, "contrast": [0.35, 1.3],
            "p_shadow": 0.2, "shadow_gain": [0.4, 0.8],
            "p_haze": 0.3, "haze_transmission": [0.4, 0.95], "airlight": [170.0, 250.0],
            "p_blur": 0.3, "blur_sigma_px": [0.3, 2.0],
            "p_noise": 0.3, "noise_sigma": [1.0, 8.0],
            "p_grey": 0.05,
            "p_jpeg": 0.3, "jpeg_quality": [5, 70],
        },
    },
    "model": {
        "embedding_dim": 16,
        "radius": 32.0,
        # backbone "resnet" (the keys below) or "efficientnet_lite0" (pretrained, stages, head);
        # pooling "average" or "flatten" (train.embedding.model.EmbeddingBranch); quarter_turns
        # None, or {invariant: I, sign: S}: a descriptor that turns with the crop
        # (train.embedding.quarter_turn).
        "image": {"backbone": "resnet", "pretrained": False, "stages": 7, "head": True,
                  "pooling": "average", "quarter_turns": None,
                  "block": "basic", "stem_width": 32, "stem_kernel": 7, "stem_pool": False,
                  "widths": [32, 64, 128, 256], "blocks": [1, 1, 1, 1],
                  "mean": [0.485, 0.456, 0.406], "std": [0.229, 0.224, 0.225]},
        "map": {"backbone": "resnet", "pretrained": False, "stages": 7, "head": True,
                "pooling": "average", "quarter_turns": None,
                "block": "basic", "stem_width": 32, "stem_kernel": 7, "stem_pool": False,
                "widths": [32, 64, 128, 256], "blocks": [1, 1, 1, 1],
                "mean": [0.485, 0.456, 0.406], "std": [0.229, 0.224, 0.225]},
    },
    # reduction "family_mean": mean(cross) + intra_weight·mean(intra) (the skeleton's);
    # "triplet_mean": (Σ cross + intra_weight·Σ intra) / (number of triplets), so with
    # intra_weight 1 every triplet of eq. 1 weighs the same whatever n, K and R.
    # turn_weight (quarter-turn map branches only): weight of the own-turn family, each image
    # against its own place's map and that map's three other quarter turns (loss.own_turn_terms).
    "loss": {"alpha": 0.15, "intra_weight": 0.5, "reduction": "family_mean", "turn_weight": 0.0},
    # python -m train.tune_projection only (train.embedding.projection_tuning): the number of
    # sampler batches described once by the frozen trunks, on which the projections are trained,
    # and how many of each trunk's last layers (ResNet residual blocks) are trained with them.
    "projection_tuning": {"bank_batches": 300, "trainable_blocks": 0},
    "train": {
        "steps": 1000,
        "lr": 1.0e-3,
        "schedule": "cosine",    # "cosine": linear warm-up then cosine decay; "constant"
        "warmup_steps": 100,
        "min_lr_ratio": 0.01,    # cosine decays to lr * min_lr_ratio
        "weight_decay": 0.0,
        "bf16": True,            # bf16 autocast on CPU (its speed: ../shared/docs/toolchain.md)
        "channels_last": True,
        "threads": 2,
        "log_every": 10,
        "checkpoint_every": 200,
        "val_every": 200,
        "val_pairs": 500,
        "val_tiles": None,       # None: all val tiles
        "train_tiles": None,     # None: all train tiles
        # A run directory (relative to the repository) whose checkpoint initialises every
        # parameter of the same name and shape before step 0 (warm start), or an export's
        # directory (model.yaml, image.onnx, map.onnx: every weight, train.embedding.from_export);
        # None: random init.
        "init_from": None,
    },
}


def data_root(config: dict | None = None) -> Path:
    """Directory of the pix2pix maps data: the config's data.root, else $AERLOC_DATA, else
    REPO_ROOT/../shared/data/pix2pix-maps."""
    if config is not None and config["data"].get("root"):
        return Path(config["data"]["root"])
    if os.environ.get("AERLOC_DATA"):
        return Path(os.environ["AERLOC_DATA"])
    return REPO_ROOT.parent / "shared" / "data" / "pix2pix-maps"


def cache_dir(config: dict | None = None) -> Path:
    if config is not None and config["data"].get("cache_dir"):
        return Path(config["data"]["cache_dir"])
    return REPO_ROOT / "build" / "cache"


def merge(base: dict, override: dict, new_keys: bool = False) -> dict:
    """Recursive merge; unknown keys are rejected so that a typo cannot silently do nothing,
    unless ``new_keys`` (one config file on the one it names as its ``base``: the defaults'
    merge rejects unknown keys afterwards)."""
    merged = copy.deepcopy(base)
    for key, value in override.items():
        if key not in merged and not new_keys:
            raise KeyError(f"unknown config key {key!r}")
        if isinstance(merged.get(key), dict) and isinstance(value, dict):
            merged[key] = merge(merged[key], value, new_keys)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def parse_overrides(overrides: list[str]) -> dict:
    """``["train.steps=10", "data.views=3"]`` → nested dict (values parsed as YAML)."""
    nested: dict = {}
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"override {item!r} is not key=value")
        node = nested
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = yaml.safe_load(value)
    return nested


def read_config_file(path: str | Path, _chain: tuple[Path, ...] = ()) -> dict:
    """A config file as a dict, on top of the file its ``base`` key names (relative to its own
    directory, recursively), so that a run that changes a few settings of another says only
    those: v6.yaml is ``base: v3.yaml`` and what it changes."""
    path = Path(path).resolve()
    if path in _chain:
        raise ValueError(f"config {path}: its base chain returns to itself ({' → '.join(p.name for p in _chain + (path,))})")
    with open(path) as f:
        raw = yaml.safe_load(f) or {}
    if not isinstance(raw, dict):
        raise ValueError(f"config {path}: not a mapping")
    base = raw.pop("base", None)
    if base is None:
        return raw
    if not isinstance(base, str):
        raise ValueError(f"config {path}: base must be a file name, not {base!r}")
    return merge(read_config_file(path.parent / base, _chain + (path,)), raw, new_keys=True)


def load_config(path: str | Path | None = None, overrides: list[str] | None = None) -> dict:
    config = DEFAULTS
    if path is not None:
        config = merge(config, read_config_file(path))
    return merge(config, parse_overrides(overrides or []))


def save_config(config: dict, directory: str | Path) -> Path:
    path = Path(directory) / CONFIG_NAME
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, yaml.safe_dump(config, sort_keys=False))
    return path
