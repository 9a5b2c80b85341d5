import json
from pathlib import Path

import pytest
import torch

from train.embedding import export
from train.embedding.data import TileStore
from train.embedding.model import EmbeddingModel, true_match_ranks
from train.evaluation import evaluate


def test_perfect_embedding_has_full_recall():
    descriptors = torch.randn(1000, 16)
    curve = evaluate.recall_curve(true_match_ranks(descriptors, descriptors.clone()))
    assert set(curve.values()) == {1.0}


def test_random_embedding_recall_is_about_k_percent():
    generator = torch.Generator().manual_seed(0)
    images, maps = torch.randn(4000, 16, generator=generator), torch.randn(4000, 16, generator=generator)
    curve = evaluate.recall_curve(true_match_ranks(images, maps))
    assert curve[1.0] == pytest.approx(0.01, abs=0.006)
    assert curve[5.0] == pytest.approx(0.05, abs=0.012)
    assert curve[20.0] == pytest.approx(0.20, abs=0.025)
    values = list(curve.values())
    assert values == sorted(values)


def oracle(branch, views):
    """The synthetic map half is 255 − aerial: inverting it recovers the aerial pixels."""
    return (views if branch == "image" else 255 - views).flatten(1)


@pytest.fixture
def exported_models(tiny_config, tmp_path):
    out = tmp_path / "models"
    views = export.parity_views(tiny_config, count=4)
    export.export_models(EmbeddingModel.build(tiny_config), tiny_config, out, {"image": views[0], "map": views[1]})
    return out


def test_pairs_are_aligned(tiny_config):
    """The synthetic map half is 255 − aerial: an oracle that inverts it retrieves every pair."""
    result = evaluate.evaluate_recall(oracle, tiny_config, pairs=200, split="val", seed=0)
    assert result["top1_percent_recall"] == 1.0 and result["median_rank"] == 0


def test_recall_cli_on_exported_models(exported_models, tmp_path, capsys):
    out = exported_models
    evaluate.main(["recall", "--models", str(out), "--pairs", "100"])
    result = json.loads((out / "recall_val.json").read_text())
    assert result["pairs"] == 100 and 0 <= result["top1_percent_recall"] <= 1
    assert (out / "recall_val.png").stat().st_size > 0
    assert "top-1% recall" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="evaluate: error"):
        evaluate.main(["recall", "--models", str(tmp_path / "missing")])


def test_the_shipped_models_retrieve_real_val_pairs(real_data_root, tmp_path, capsys):
    """The shipped models on real val tiles, as models/README.md reports them (82% top-1% recall
    over 5000 pairs): 200 pairs put the truth in the top 1% for well over 65% of them (a binomial
    spread of about 3 points), where a broken crop, colour order or normalisation falls to chance."""
    shipped = Path(__file__).resolve().parents[4] / "models"
    evaluate.main(["recall", "--models", str(shipped), "--pairs", "200", "--out", str(tmp_path)])
    result = json.loads((tmp_path / "recall_val.json").read_text())
    assert result["pairs"] == 200 and result["top1_percent_recall"] > 0.65, result
    assert "top-1% recall" in capsys.readouterr().out


def test_the_onnx_encoder_describes_in_batches_as_in_one_call():
    """More views than one batch: every view described once, in order, as a single call would."""
    shipped = Path(__file__).resolve().parents[4] / "models"
    encoder = evaluate.OnnxEncoder(shipped)
    side = encoder.config["data"]["input_px"]
    views = torch.rand(7, 3, side, side) * 255
    batched = encoder("map", views, batch=3)
    assert batched.shape == (7, 16)
    torch.testing.assert_close(batched, encoder("map", views, batch=7), atol=1e-4, rtol=0)


def test_orientation_oracle_finds_the_true_orientation(tiny_config):
    """With the pixel oracle, only the map at the image's own yaw matches (up to the synthetic
    tiles' JPEG noise)."""
    result = evaluate.evaluate_orientation(oracle, tiny_config, places=50, split="val", seed=0)
    assert result["nearest_is_true_orientation"] == 1.0 and result["nearest_within_one_bin"] == 1.0
    distances = result["mean_distance_by_offset_deg"]
    assert list(distances) == [0, 45, 90, 135, 180, 225, 270, 315]
    assert distances[0] < 0.2 * min(list(distances.values())[1:])


def test_orientation_is_split_by_whether_the_image_retrieves_its_place(tiny_config):
    """Half the images are noise, so they retrieve nothing: the split shows the oracle's
    orientation is right for every image that finds its place."""
    def half_blind(branch, views):
        descriptors = oracle(branch, views)
        if branch == "image":
            generator = torch.Generator().manual_seed(1)
            descriptors[::2] = torch.rand(descriptors[::2].shape, generator=generator) * 255
        return descriptors

    result = evaluate.evaluate_orientation(half_blind, tiny_config, places=100, split="val", seed=0)
    assert 0.45 <= result["retrieved_share"] <= 0.55  # a noise image may find a place by chance
    assert result["nearest_is_true_orientation_if_retrieved"] == 1.0
    assert result["nearest_is_true_orientation_if_not_retrieved"] < 0.5
    assert result["nearest_is_true_orientation"] < 0.8


def test_orientation_cli_writes_its_json(exported_models, capsys):
    out = exported_models
    evaluate.main(["orientation", "--models", str(out), "--pairs", "20"])
    result = json.loads((out / "orientation_val.json").read_text())
    assert result["places"] == 20 and 0 <= result["nearest_is_true_orientation"] <= 1
    assert "nearest orientation correct" in capsys.readouterr().out


def test_rotated_recall_oracle_matches_only_the_true_orientation(tiny_config):
    """The pixel oracle retrieves every pair at offset 0 and, against all 8 orientations of
    every place, still finds the true one; a map turned by k·45° is no longer its match."""
    result = evaluate.evaluate_orientation(oracle, tiny_config, places=200, split="val", seed=0)
    by_offset = result["top1_percent_recall_by_offset_deg"]
    assert list(by_offset) == [0, 45, 90, 135, 180, 225, 270, 315]
    assert by_offset[0] == 1.0
    assert max(by_offset[d] for d in (90, 135, 180, 225, 270)) < 0.1
    assert max(by_offset[45], by_offset[315]) < 0.5   # 8 px blocks: 45° turns still overlap
    assert result["database_all_orientations"] == 1600
    assert result["top1_percent_recall_all_orientations"] == 1.0
    assert result["median_rank_all_orientations"] == 0


def colour_means(branch, views):
    """Rotation-blind: the mean colour of a square crop is (almost) the same at 90° turns."""
    return (views if branch == "image" else 255 - views).mean(dim=(2, 3))


def test_rotated_recall_exposes_a_quarter_turn_blind_encoder(tiny_config):
    result = evaluate.evaluate_orientation(colour_means, tiny_config, places=200, split="val", seed=0)
    by_offset = result["top1_percent_recall_by_offset_deg"]
    assert by_offset[0] > 0.3
    for quarter_turn in (90, 180, 270):   # the same ground: taken for a match
        assert by_offset[quarter_turn] > 0.8 * by_offset[0]
    # against every orientation of every place the 3 quarter-turned copies tie with the true
    # map (median rank 1, the oracle's is 0); they are too few to leave the top 1% of 8N
    assert result["nearest_is_true_orientation"] < 0.5
    assert result["median_rank_all_orientations"] >= 1


def test_recall_cli_rotated_reports_the_same_places(exported_models, capsys):
    out = exported_models
    evaluate.main(["recall", "--models", str(out), "--pairs", "100", "--rotated"])
    result = json.loads((out / "recall_val.json").read_text())
    rotated = result["rotated"]
    assert rotated["places"] == 100 and rotated["seed"] == result["seed"]
    assert list(rotated["top1_percent_recall_by_offset_deg"]) == [str(d) for d in range(0, 360, 45)]
    assert rotated["top1_percent_recall_by_offset_deg"]["0"] == result["top1_percent_recall"]
    assert 0 <= rotated["top1_percent_recall_all_orientations"] <= 1
    assert "rotated: top-1% recall with the map turned by 0°" in capsys.readouterr().out


def test_an_appearance_variant_changes_the_aerial_half_only(tiny_config):
    store = TileStore.from_config(tiny_config, "val")
    bright = evaluate.appearance_store(store, "bright")
    assert (bright.rasters[:, 3:] == store.rasters[:, 3:]).all()
    assert bright.rasters[:, :3].mean() > store.rasters[:, :3].mean() + 10
    # The oracle inverts the map; a brightened aerial half no longer equals it everywhere.
    plain = evaluate.evaluate_recall(oracle, tiny_config, pairs=100, split="val", seed=0)
    changed = evaluate.evaluate_recall(oracle, tiny_config, pairs=100, split="val", seed=0,
                                       variant="contrast")
    assert plain["variant"] == "none" and changed["variant"] == "contrast"
    assert plain["median_rank"] == 0


def test_recall_cli_reports_each_variant(exported_models, capsys):
    evaluate.main(["recall", "--models", str(exported_models), "--pairs", "60",
                   "--variants", "colour", "blur"])
    result = json.loads((exported_models / "recall_val.json").read_text())
    assert set(result["variants"]) == {"colour", "blur"}
    assert all(0 <= row["top1_percent_recall"] <= 1 for row in result["variants"].values())
    assert "blur: top-1%" in capsys.readouterr().out
