"""Training and validation samples of the terrain classifier: decoded tiles, 28×28 patches
labelled by the majority class of their central stride×stride block, grids of patches cut as
one crop, and their augmentation."""
from __future__ import annotations

import numpy as np
import torch

from ..core.atomic import atomic_path
from ..core.config import cache_dir, data_root
from ..embedding.data import decode_tile, tile_paths
from .classes import CLASSES, decode_map, decoding_sha256


PATCH_PX = 28
STRIDE_PX = 4
# Dense mode: pad so that output cell b is centred on input pixel (b + 0.5)·stride:
# the patch of cell b spans [b·stride + stride/2 − 14, … + 14) = [4b − 12, 4b + 16).
DENSE_PAD_PX = PATCH_PX // 2 - STRIDE_PX // 2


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
