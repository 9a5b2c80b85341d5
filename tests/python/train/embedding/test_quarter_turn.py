import math

import numpy as np
import pytest
import torch

from tests.python.train.conftest import tiny_overrides
from train.core.config import load_config
from train.embedding.data import Poses, TileStore, render_poses
from train.embedding.model import EmbeddingModel
from train.embedding.quarter_turn import QuarterTurns, turn_crops

TURNS = QuarterTurns(16, invariant=4, sign=2)


def test_a_crop_turned_by_a_quarter_is_the_crop_rendered_90_degrees_further(real_data_root, tmp_path):
    config = load_config(None, tiny_overrides(real_data_root, tmp_path / "cache")
                         + ["data.tile_gsd_m=0.9", "data.downsample=2"])
    store = TileStore.from_config(config, "val", limit=2)
    yaws = 0.4 + np.arange(4) * math.pi / 2
    poses = Poses(np.ones(4, int), np.full(4, store.transform(1).x0 + 250.0), np.full(4, 260.0),
                  yaws, np.full(4, 115.2))
    _, maps = render_poses(store, poses, 48)
    for k in (1, 2, 3):
        torch.testing.assert_close(turn_crops(maps[:1], k), maps[k:k + 1], atol=1e-3, rtol=0)
    assert (maps[0] - maps[1]).abs().mean() > 5  # the turn is not the identity on real ground


def test_the_action_turns_pairs_negates_signs_and_keeps_the_invariant_part():
    desc = torch.randn(5, 16)
    once = TURNS.act(desc, 1)
    torch.testing.assert_close(once[:, :4], desc[:, :4])
    torch.testing.assert_close(once[:, 4:6], -desc[:, 4:6])
    torch.testing.assert_close(once[:, 6::2], -desc[:, 7::2])
    torch.testing.assert_close(once[:, 7::2], desc[:, 6::2])
    half = TURNS.act(desc, 2)
    torch.testing.assert_close(half[:, :6], desc[:, :6])
    torch.testing.assert_close(half[:, 6:], -desc[:, 6:])
    for k in range(-4, 5):  # a rotation of order four
        torch.testing.assert_close(TURNS.act(TURNS.act(desc, k), 1), TURNS.act(desc, k + 1))
        torch.testing.assert_close(TURNS.act(desc, k).norm(dim=1), desc.norm(dim=1))
    torch.testing.assert_close(TURNS.act(desc, 4), desc)


@pytest.fixture
def turning_model(tiny_config):
    tiny_config["model"]["map"]["quarter_turns"] = {"invariant": 4, "sign": 2}
    torch.manual_seed(0)
    return EmbeddingModel.build(tiny_config).eval()


def test_the_map_descriptor_turns_with_the_crop(turning_model):
    crops = torch.rand(6, 3, 16, 16) * 255
    with torch.no_grad():
        desc = turning_model.map(crops)
        for k in (1, 2, 3):
            torch.testing.assert_close(turning_model.map(turn_crops(crops, k)),
                                       TURNS.act(desc, k), atol=1e-4, rtol=0)
        half_turn = (turning_model.map(turn_crops(crops, 2)) - desc).norm(dim=1)
    torch.testing.assert_close(half_turn, 2 * desc[:, 6:].norm(dim=1), atol=1e-4, rtol=0)
    torch.testing.assert_close(desc.norm(dim=1), torch.full((6,), 32.0))
    # The image branch is left as it was: it learns to match.
    assert turning_model.image.quarter_turns is None


def test_every_map_is_a_negative_of_itself_at_its_other_quarter_turns(turning_model, tiny_config):
    """An orientation-blind map descriptor (all in the invariant part) coincides with its turns,
    which the loss takes as negatives: it costs more than one that the turns move away."""
    tiny_config["model"]["map"]["quarter_turns"] = None
    plain = EmbeddingModel.build(tiny_config)
    location = torch.arange(4).repeat_interleave(2)
    blind = torch.zeros(8, 16)
    blind[:, :4] = torch.randn(4, 4).repeat_interleave(2, 0)
    turning = torch.zeros(8, 16)
    turning[:, 6:10] = torch.randn(4, 4).repeat_interleave(2, 0)
    extra = {}
    for name, maps in (("blind", blind), ("turning", turning)):
        maps = torch.nn.functional.normalize(maps, dim=1) * 32
        output = {"map": maps, "image": maps.clone()}
        extra[name] = turning_model.loss(output, location) - plain.loss(output, location)
    assert extra["blind"] > 0.1
    assert extra["blind"] > 10 * extra["turning"]


def test_the_own_turn_family_charges_what_a_half_turn_leaves_alone(turning_model):
    """Two descriptors that tell places apart equally well: one with its energy where a half turn
    leaves it (invariant and sign dimensions), one in the pairs. Only the first costs the family."""
    location = torch.arange(4).repeat_interleave(2)
    kept, paired = torch.zeros(8, 16), torch.zeros(8, 16)
    kept[:, :6] = torch.randn(4, 6).repeat_interleave(2, 0)
    paired[:, 6:12] = kept[:, :6]
    cost = {}
    for name, maps in (("kept", kept), ("paired", paired)):
        maps = torch.nn.functional.normalize(maps, dim=1) * 32
        output = {"map": maps, "image": maps.clone()}
        turning_model.loss_config["turn_weight"] = 0.0
        without = turning_model.loss(output, location)
        turning_model.loss_config["turn_weight"] = 1.0
        cost[name] = turning_model.loss(output, location) - without
    assert cost["kept"] > 0.2  # the half turn alone: ln 2 / 3
    assert cost["kept"] > 5 * cost["paired"]


def test_the_own_turn_family_needs_a_turning_map_branch(tiny_config):
    tiny_config["model"]["map"]["quarter_turns"] = None
    tiny_config["loss"]["turn_weight"] = 1.0
    plain = EmbeddingModel.build(tiny_config)
    maps = torch.nn.functional.normalize(torch.randn(4, 16), dim=1) * 32
    with pytest.raises(ValueError, match="quarter_turns"):
        plain.loss({"map": maps, "image": maps.clone()}, torch.arange(2).repeat_interleave(2))


@pytest.mark.parametrize("invariant,sign", [(4, 1), (-1, 2), (16, 2)])
def test_a_split_that_leaves_no_even_number_of_pair_dimensions_is_refused(invariant, sign):
    with pytest.raises(ValueError, match="even number"):
        QuarterTurns(16, invariant, sign)


def test_the_metadata_names_the_split():
    assert QuarterTurns.from_metadata(TURNS.metadata(), 16) == TURNS
    assert QuarterTurns.from_metadata(None, 16) is None
    assert QuarterTurns.from_config(None, 16) is None
