"""train.terrain.patches: patch labels, augmentation that turns the labels with the crop, the
decoded-tile cache."""
import numpy as np
import pytest
import torch

from tests.python.train.terrain.conftest import AERIAL_COLOUR, HALF_PX
from train.terrain.classes import BUILDING, OTHER, ROAD, VEGETATION, WATER
from train.terrain.patches import (DENSE_PAD_PX, augment, block_majority, crop_labels, decoded_tiles,
                                   dihedral, even_patches, grid_side)


def test_block_majority_and_patch_labels():
    classes = np.zeros((8, 8), np.uint8)
    classes[:4, 4:] = WATER
    classes[4:, :4] = ROAD
    classes[4, 4:7] = BUILDING    # 3 of 16 in the lower right block: OTHER keeps it
    assert block_majority(classes, 4).tolist() == [[OTHER, WATER], [ROAD, OTHER]]
    tie = np.array([[VEGETATION, VEGETATION], [BUILDING, BUILDING]], np.uint8)
    assert block_majority(tie, 2).tolist() == [[BUILDING]]   # ties: the lower index

    # The label of a 28×28 patch is its central 4×4 block [12, 16)²; a 36 px crop holds a 3×3
    # grid of patches at 4 px spacing.
    crop = np.full((1, 36, 36), OTHER, np.uint8)
    crop[0, 12:16, 12:16] = WATER
    crop[0, 20:24, 16:20] = ROAD
    assert grid_side(36) == 3 and DENSE_PAD_PX == 12
    assert crop_labels(crop).tolist() == [[[WATER, OTHER, OTHER], [OTHER, OTHER, OTHER],
                                           [OTHER, ROAD, OTHER]]]
    assert crop_labels(crop[:, :28, :28]).tolist() == [[[WATER]]]
    with pytest.raises(ValueError, match="crop_px must be 28"):
        grid_side(30)


def test_augmentation_turns_the_label_grid_with_the_crop():
    rng = np.random.default_rng(0)
    classes = torch.from_numpy(rng.integers(0, 5, (16, 36, 36)).astype(np.uint8))
    labels = torch.from_numpy(crop_labels(classes.numpy()).astype(np.int64))
    turns, flip = torch.arange(16) % 4, torch.arange(16) >= 8
    # Labels of the turned class crops = the turned label grids: the patch grid is symmetric.
    turned = crop_labels(dihedral(classes, turns, flip).numpy())
    assert np.array_equal(turned, dihedral(labels, turns, flip).numpy())

    data = {"brightness": 0.0, "contrast": 0.0, "channel_gain": 0.0, "noise": 0.0}
    crops = classes.float().unsqueeze(1).expand(16, 3, 36, 36).contiguous()
    out, out_labels = augment(crops, labels, data, torch.Generator().manual_seed(3))
    assert np.array_equal(crop_labels(out[:, 0].round().to(torch.uint8).numpy()), out_labels.numpy())
    assert not torch.equal(out, crops)
    jitter = {"brightness": 0.2, "contrast": 0.2, "channel_gain": 0.08, "noise": 3.0}
    bright, _ = augment(torch.full((64, 3, 28, 28), 128.0), torch.zeros(64, 1, 1, dtype=torch.long),
                        jitter, torch.Generator().manual_seed(0))
    means = bright.mean(dim=(1, 2, 3))
    assert 0 <= bright.min() and bright.max() <= 255
    assert means.min() < 120 and means.max() > 136 and (means - 128).abs().max() < 0.35 * 128


def test_decoded_tiles_are_cached_with_their_labels(terrain_root, skeleton):
    tiles = decoded_tiles(skeleton, "train")
    assert tiles.shape == (6, 4, HALF_PX, HALF_PX) and tiles.dtype == np.uint8
    assert np.array_equal(decoded_tiles(skeleton, "train", 2), tiles[:2])
    # The map half decodes to the blocks it was drawn from (JPEG at quality 95).
    aerial = tiles[0, :3].astype(int)
    for cls, colour in AERIAL_COLOUR.items():
        inside = (tiles[0, 3] == cls)
        if inside.any():
            assert np.abs(aerial[:, inside].mean(1) - colour).max() < 12
    patches, labels = even_patches(tiles, 5, seed=0)
    assert patches.shape == (30, 3, 28, 28) and labels.shape == (30,)
    again, _ = even_patches(tiles, 5, seed=0)
    assert torch.equal(patches, again)
