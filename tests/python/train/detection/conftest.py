"""Fixtures of the detector's tests: synthetic tiles with bright roofs on a known map, and the
skeleton config over them."""
import numpy as np
import pytest
from PIL import Image

from tests.python.train.conftest import REPO_ROOT
from train.training.task import load_task_config

SKELETON = REPO_ROOT / "python" / "train" / "configs" / "detector_skeleton.yaml"


BACKGROUND, BUILDING, ROAD = (232, 228, 220), (244, 241, 236), (252, 252, 252)


TILE_PX = 120


def write_building_tiles(directory, count, seed):
    """Map halves in the map's real colours (background, buildings, a street) and aerial halves
    with dark ground and bright roofs at the same places, as JPEGs like the data set."""
    rng = np.random.default_rng(seed)
    directory.mkdir(parents=True)
    for index in range(1, count + 1):
        cartographic = np.empty((TILE_PX, TILE_PX, 3), np.uint8)
        cartographic[:] = BACKGROUND
        aerial = np.full((TILE_PX, TILE_PX, 3), 60, np.uint8)
        cartographic[:, 57:63] = ROAD
        aerial[:, 57:63] = 120
        for _ in range(14):
            w, h = rng.integers(6, 14, 2)
            x, y = rng.integers(2, TILE_PX - 16, 2)
            cartographic[y:y + h, x:x + w] = BUILDING
            aerial[y:y + h, x:x + w] = 220
        Image.fromarray(np.concatenate([aerial, cartographic], 1)).save(directory / f"{index}.jpg",
                                                                         quality=95)


@pytest.fixture(scope="module")
def building_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("buildings")
    write_building_tiles(root / "train", 4, seed=0)
    write_building_tiles(root / "val", 2, seed=1)
    return root


@pytest.fixture
def skeleton_config(building_root, tmp_path):
    return load_task_config(SKELETON, [f"data.root={building_root}",
                                       f"data.cache_dir={tmp_path / 'cache'}", "data.tile_gsd_m=1.0"])
