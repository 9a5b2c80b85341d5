import math

import numpy as np
import pytest
import torch
from PIL import Image

from train.embedding.data import (TileStore, TripletBatchSampler, decode_tile, evaluation_poses, load_tiles,
                                  random_erasing, render_poses)


def no_erasing(config):
    config["data"]["erasing"]["p"] = 0.0
    return config


def test_decode_tile_splits_aerial_and_map_halves(tmp_path):
    pixels = np.zeros((8, 16, 3), dtype=np.uint8)
    pixels[:, :8] = (200, 0, 0)
    pixels[:, 8:] = (0, 0, 200)
    Image.fromarray(pixels).save(tmp_path / "1.png")
    tile = decode_tile(tmp_path / "1.png", factor=2)
    assert tile.shape == (6, 4, 4) and tile.dtype == np.uint8
    np.testing.assert_array_equal(tile[:, 0, 0], [200, 0, 0, 0, 0, 200])


def test_load_tiles_caches_and_reloads(synthetic_data_root, tmp_path):
    first = load_tiles("train", 2, synthetic_data_root, tmp_path)
    assert first.shape == (4, 6, 60, 60)
    assert (tmp_path / "train_x2.npy").exists()
    again = load_tiles("train", 2, synthetic_data_root, tmp_path)
    np.testing.assert_array_equal(first, again)
    assert load_tiles("train", 2, synthetic_data_root, tmp_path, limit=2).shape[0] == 2


def test_batch_shapes_and_location_labels(tiny_config):
    store = TileStore.from_config(tiny_config, "train")
    batch = TripletBatchSampler(store, tiny_config, seed=0).sample()
    n, k, px = 4, 2, 16
    assert batch["images"].shape == batch["maps"].shape == (n * k, 3, px, px)
    assert batch["images"].dtype == torch.float32
    torch.testing.assert_close(batch["location"], torch.tensor([0, 0, 1, 1, 2, 2, 3, 3]))
    assert 0 <= batch["images"].min() and batch["images"].max() <= 255 + 1e-3  # bilinear rounding


def test_crops_stay_inside_their_tile(tiny_config):
    store = TileStore.from_config(tiny_config, "train")
    # A raster of ones renders exactly 1 everywhere unless a sample falls outside it (zeros).
    store = TileStore(np.ones_like(store.rasters), store.gsd)
    sampler = TripletBatchSampler(store, no_erasing(tiny_config), seed=1)
    width, height = store.size_m
    for _ in range(20):
        batch = sampler.sample()
        poses = batch["poses"]
        for p in range(len(poses)):
            x0 = store.transform(int(poses.tile[p])).x0
            half = poses.footprint[p] / 2
            c, s = math.cos(poses.yaw[p]), math.sin(poses.yaw[p])
            for bx, by in ((half, half), (half, -half), (-half, half), (-half, -half)):
                x = poses.x[p] + c * bx - s * by
                y = poses.y[p] + s * bx + c * by
                assert x0 <= x <= x0 + width and 0 <= y <= height
        torch.testing.assert_close(batch["images"], torch.ones_like(batch["images"]))


def test_same_pose_renders_both_domains(tiny_config):
    store = TileStore.from_config(tiny_config, "train")
    identical = store.rasters.copy()
    identical[:, 3:] = identical[:, :3]
    batch = TripletBatchSampler(TileStore(identical, store.gsd), no_erasing(tiny_config),
                                seed=2).sample()
    torch.testing.assert_close(batch["images"], batch["maps"], rtol=0, atol=0)
    poses = evaluation_poses(store, 10, 20.0, seed=0)
    images, maps = render_poses(TileStore(identical, store.gsd), poses, 16)
    torch.testing.assert_close(images, maps, rtol=0, atol=0)


def test_augmentations_follow_the_paper(tiny_config):
    tiny_config["data"]["locations"], tiny_config["data"]["views"] = 200, 5
    tiny_config["data"]["distinct_tiles"] = False  # 200 locations on 4 tiles
    store = TileStore.from_config(tiny_config, "train")
    poses = TripletBatchSampler(store, tiny_config, seed=3).poses()
    yaw = poses.yaw.reshape(200, 5)
    jitter = np.degrees(yaw - yaw.mean(axis=1, keepdims=True))
    assert 3.5 < jitter.std() * math.sqrt(5 / 4) < 6.5   # N(0, 5°) around the base yaw
    base = np.mod(yaw.mean(axis=1), 2 * math.pi)
    assert np.histogram(base, bins=4, range=(0, 2 * math.pi))[0].min() > 30  # all orientations
    scale = poses.footprint / 20.0
    assert 0.707 <= scale.min() and scale.max() <= 1.414 and scale.std() > 0.15
    x = poses.x.reshape(200, 5)
    spread = x.max(axis=1) - x.min(axis=1)
    assert spread.max() <= 10.0 and spread.mean() > 3.0   # shifts within ±5 m of the location
    assert len(set(poses.tile)) == len(store)


def test_random_erasing_is_independent_per_image():
    generator = torch.Generator().manual_seed(0)
    batch = torch.full((400, 3, 32, 32), 100.0)
    fill = torch.tensor([1.0, 2.0, 3.0])
    erased = random_erasing(batch, fill, 0.5, (0.02, 0.33), (0.3, 3.3), generator)
    changed = (erased != 100.0).any(dim=1)
    fraction = changed.flatten(1).float().mean(dim=1)
    hit = fraction > 0
    assert 0.4 < hit.float().mean() < 0.6
    assert fraction[hit].min() >= 0.015 and fraction[hit].max() <= 0.35
    first = int(hit.nonzero()[0, 0])
    erased_pixels = erased[first][:, changed[first]]           # (3, erased pixel count)
    torch.testing.assert_close(erased_pixels, fill[:, None].expand_as(erased_pixels))

    def box(mask):
        rows, cols = mask.any(dim=1).nonzero()[:, 0], mask.any(dim=0).nonzero()[:, 0]
        assert mask.sum() == len(rows) * len(cols)             # a filled rectangle
        return rows[0].item(), rows[-1].item(), cols[0].item(), cols[-1].item()

    boxes = [box(mask) for mask in changed[hit]]
    assert len(set(boxes)) > 0.9 * len(boxes)                  # drawn per image
    untouched = random_erasing(batch, fill, 0.0, (0.02, 0.33), (0.3, 3.3), generator)
    torch.testing.assert_close(untouched, batch)


def test_sampler_is_seeded_and_resumable(tiny_config):
    store = TileStore.from_config(tiny_config, "train")
    a, b = TripletBatchSampler(store, tiny_config, 7), TripletBatchSampler(store, tiny_config, 7)
    torch.testing.assert_close(a.sample()["images"], b.sample()["images"])
    state = a.state_dict()
    expected = a.sample()
    c = TripletBatchSampler(store, tiny_config, 99)
    c.load_state_dict(state)
    got = c.sample()
    torch.testing.assert_close(got["images"], expected["images"])
    torch.testing.assert_close(got["maps"], expected["maps"])


def test_margin_larger_than_tile_is_rejected(tiny_config):
    store = TileStore.from_config(tiny_config, "train")
    with pytest.raises(ValueError):
        evaluation_poses(store, 5, footprint_m=200.0, seed=0)


def test_locations_of_a_batch_lie_on_distinct_tiles(tiny_config):
    store = TileStore.from_config(tiny_config, "train")
    sampler = TripletBatchSampler(store, tiny_config, seed=2)
    k = tiny_config["data"]["views"]
    for _ in range(10):
        tiles = sampler.sample()["poses"].tile[::k]
        assert len(set(tiles.tolist())) == len(tiles)


def test_more_locations_than_tiles_is_refused_with_distinct_tiles(tiny_config):
    store = TileStore.from_config(tiny_config, "train")
    tiny_config["data"]["locations"] = len(store) + 1
    with pytest.raises(ValueError, match="tiles"):
        TripletBatchSampler(store, tiny_config, seed=0)


def test_rotation_negatives_are_the_first_view_turned_by_other_multiples_of_45_degrees(tiny_config):
    tiny_config["data"]["rotation_negatives"] = 3
    config = no_erasing(tiny_config)
    store = TileStore.from_config(config, "train")
    sampler = TripletBatchSampler(store, config, seed=4)
    batch = sampler.sample()
    n, k, r = config["data"]["locations"], config["data"]["views"], 3
    assert batch["maps"].shape[0] == n * k + n * r and batch["images"].shape[0] == n * k
    # Re-draw the same batch's poses and check the rotated crops against a direct rendering.
    sampler.load_state_dict(TripletBatchSampler(store, config, seed=4).state_dict())
    poses = sampler.poses()
    rotated = sampler.rotated(poses)
    for i in range(n):
        turns = (rotated.yaw[i * r:(i + 1) * r] - poses.yaw[i * k]) / (math.pi / 4)
        np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
        assert len(set(np.round(turns).astype(int))) == r and set(np.round(turns)) <= set(range(1, 8))
        assert (rotated.x[i * r:(i + 1) * r] == poses.x[i * k]).all()
    _, direct = render_poses(store, rotated, config["data"]["input_px"])
    torch.testing.assert_close(batch["maps"][n * k:], direct)


# The camera residual is a small warp (a few pixels at the edges): a smaller mean change.
@pytest.mark.parametrize("augmentation, change", [("photometric", 1.0), ("camera_residual", 0.2)])
def test_aerial_augmentation_changes_the_images_only(tiny_config, augmentation, change):
    config = no_erasing(tiny_config)
    store = TileStore.from_config(config, "train")
    plain = TripletBatchSampler(store, config, seed=5).sample()
    config["data"][augmentation]["enabled"] = True
    augmented = TripletBatchSampler(store, config, seed=5).sample()
    torch.testing.assert_close(plain["maps"], augmented["maps"])
    assert (plain["images"] - augmented["images"]).abs().mean() > change


def test_rotation_always_puts_the_half_turn_among_every_locations_negatives(tiny_config):
    tiny_config["data"].update(rotation_negatives=3, rotation_always=[4])
    store = TileStore.from_config(tiny_config, "train")
    sampler = TripletBatchSampler(store, tiny_config, seed=6)
    poses = sampler.poses()
    rotated = sampler.rotated(poses)
    n, k, r = tiny_config["data"]["locations"], tiny_config["data"]["views"], 3
    drawn = set()
    for i in range(n):
        turns = np.round((rotated.yaw[i * r:(i + 1) * r] - poses.yaw[i * k]) / (math.pi / 4))
        assert turns[0] == 4 and len(set(turns)) == r and set(turns) <= set(range(1, 8))
        drawn |= set(turns[1:])
    assert 4 not in drawn and len(drawn) > 2


@pytest.mark.parametrize("always", [[0], [8], [4, 4], [1, 2, 3, 4]])
def test_rotation_always_outside_the_other_offsets_or_more_than_r_is_refused(tiny_config, always):
    tiny_config["data"].update(rotation_negatives=3, rotation_always=always)
    store = TileStore.from_config(tiny_config, "train")
    with pytest.raises(ValueError, match="rotation_always"):
        TripletBatchSampler(store, tiny_config, seed=0)


def test_shift_negatives_are_the_first_view_moved_within_their_range_on_its_own_tile(tiny_config):
    tiny_config["data"].update(rotation_negatives=2, shift_negatives=3, shift_negative_m=[15.0, 35.0])
    config = no_erasing(tiny_config)
    store = TileStore.from_config(config, "train")
    sampler = TripletBatchSampler(store, config, seed=7)
    batch = sampler.sample()
    n, k, r, s = config["data"]["locations"], config["data"]["views"], 2, 3
    assert batch["maps"].shape[0] == n * k + n * r + n * s
    # Re-draw the same batch's poses: the shifted crops come after the rotated ones.
    sampler.load_state_dict(TripletBatchSampler(store, config, seed=7).state_dict())
    poses = sampler.poses()
    sampler.rotated(poses)
    shifted = sampler.shifted(poses)
    first = poses[np.repeat(np.arange(n) * k, s)]
    distance = np.hypot(shifted.x - first.x, shifted.y - first.y)
    assert (15.0 <= distance).all() and (distance <= 35.0).all()
    assert (shifted.tile == first.tile).all() and (shifted.yaw == first.yaw).all()
    assert (shifted.footprint == first.footprint).all()
    _, direct = render_poses(store, shifted, config["data"]["input_px"])
    torch.testing.assert_close(batch["maps"][n * k + n * r:], direct)
    # On a raster of ones every shifted crop renders ones: none reaches off its tile.
    ones = TileStore(np.ones_like(store.rasters), store.gsd)
    for seed in range(10):
        negatives = TripletBatchSampler(ones, config, seed=seed).sample()["maps"][n * k + n * r:]
        torch.testing.assert_close(negatives, torch.ones_like(negatives))


@pytest.mark.parametrize("near_far", [[10.0, 30.0], [20.0, 45.0], [30.0, 20.0]])
def test_shift_negatives_overlapping_the_positives_or_off_the_tile_are_refused(tiny_config, near_far):
    # shift_m 5: positives lie up to 2√2·5 = 14.1 m apart; a 120 m tile less a 20 m reach leaves 40 m.
    tiny_config["data"].update(shift_negatives=1, shift_negative_m=near_far)
    store = TileStore.from_config(tiny_config, "train")
    with pytest.raises(ValueError, match="shift_negative_m"):
        TripletBatchSampler(store, tiny_config, seed=0)
