"""Shared fixtures: ``train`` on sys.path, a tiny config and a synthetic pix2pix-style data
root (small JPEG tiles) so the suite is fast and independent of the real data."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

REPO_ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO_ROOT / "python"))

from train.core.config import data_root, load_config  # noqa: E402

torch.set_num_threads(2)

TINY_TILE_PX = 120  # each half of a synthetic tile; 120 m at 1 m/px


def write_synthetic_tiles(directory: Path, count: int, seed: int) -> None:
    """Blocky random textures; the map half is a recoloured copy of the aerial half, so the
    two domains are related like the real pairs."""
    rng = np.random.default_rng(seed)
    directory.mkdir(parents=True)
    for index in range(1, count + 1):
        blocks = rng.integers(0, 256, (TINY_TILE_PX // 8, TINY_TILE_PX // 8, 3), dtype=np.uint8)
        aerial = np.kron(blocks, np.ones((8, 8, 1), dtype=np.uint8))
        pair = np.concatenate([aerial, 255 - aerial], axis=1)
        Image.fromarray(pair).save(directory / f"{index}.jpg", quality=95)


@pytest.fixture(scope="session")
def synthetic_data_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("pix2pix")
    write_synthetic_tiles(root / "train", 4, seed=0)
    write_synthetic_tiles(root / "val", 3, seed=1)
    return root


def tiny_overrides(root: Path, cache: Path) -> list[str]:
    branch = ("{block: basic, stem_width: 8, stem_kernel: 3, stem_pool: false, "
              "widths: [8, 16], blocks: [1, 1], mean: [0.5, 0.5, 0.5], std: [0.25, 0.25, 0.25]}")
    return [f"data.root={root}", f"data.cache_dir={cache}", "data.tile_gsd_m=1.0",
            "data.downsample=1", "data.footprint_m=20.0", "data.input_px=16",
            "data.locations=4", "data.views=2", "data.shift_m=5.0",
            f"model.image={branch}", f"model.map={branch}", "model.embedding_dim=16",
            "train.steps=4", "train.warmup_steps=2", "train.log_every=1",
            "train.checkpoint_every=2", "train.val_every=2", "train.val_pairs=20",
            "train.bf16=false"]


@pytest.fixture
def tiny_config(synthetic_data_root, tmp_path) -> dict:
    return load_config(None, tiny_overrides(synthetic_data_root, tmp_path / "cache"))


@pytest.fixture(scope="session")
def real_data_root() -> Path:
    root = data_root()
    if not (root / "val").is_dir():
        pytest.fail(f"pix2pix maps data not found at {root} (set AERLOC_DATA)")
    return root
