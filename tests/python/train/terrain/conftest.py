"""Fixtures of the terrain classifier's tests: synthetic tiles whose map and aerial halves show
known classes in blocks, and the skeleton config over them."""
import numpy as np
import pytest
from PIL import Image

from train.core.config import CONFIG_DIR
from train.terrain.classes import BUILDING, CLASSES, OTHER, ROAD, VEGETATION, WATER
from train.training.task import load_task_config

MAP_COLOUR = {OTHER: (232, 228, 220), BUILDING: (244, 241, 236), ROAD: (252, 252, 252),
              VEGETATION: (200, 220, 172), WATER: (176, 208, 252)}


AERIAL_COLOUR = {OTHER: (130, 115, 100), BUILDING: (210, 210, 215), ROAD: (70, 70, 75),
                 VEGETATION: (40, 95, 40), WATER: (30, 45, 95)}


HALF_PX, BLOCK_PX = 64, 16


def write_terrain_tiles(directory, count, seed, half_px=HALF_PX):
    """pix2pix-style tiles whose map half is blocks of the real map colours and whose aerial
    half is the same blocks in a class colour with noise: a learnable terrain task."""
    rng = np.random.default_rng(seed)
    directory.mkdir(parents=True)
    for index in range(1, count + 1):
        blocks = rng.integers(0, len(CLASSES), (half_px // BLOCK_PX,) * 2)
        classes = np.kron(blocks, np.ones((BLOCK_PX, BLOCK_PX), int))
        cartographic = np.array([MAP_COLOUR[c] for c in range(5)], np.uint8)[classes]
        aerial = np.array([AERIAL_COLOUR[c] for c in range(5)], float)[classes]
        aerial = np.clip(aerial + rng.normal(0, 12, aerial.shape), 0, 255).astype(np.uint8)
        Image.fromarray(np.concatenate([aerial, cartographic], 1)).save(
            directory / f"{index}.jpg", quality=95)


@pytest.fixture(scope="module")
def terrain_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("terrain_data")
    write_terrain_tiles(root / "train", 6, seed=0)
    write_terrain_tiles(root / "val", 3, seed=1)
    return root


@pytest.fixture
def skeleton(terrain_root, tmp_path):
    return load_task_config(CONFIG_DIR / "terrain_skeleton.yaml",
                            [f"data.root={terrain_root}", f"data.cache_dir={tmp_path / 'cache'}"])
