"""train.embedding.projection_tuning: the banked path is the network, and tuning moves only the
projections, on the tiny synthetic config."""
import csv

import pytest
import torch

from train.embedding.model import EmbeddingModel
from train.embedding.quarter_turn import turn_crops
from train.embedding.projection_tuning import (BANK_NAME, map_trunk_features, project, trunk_features,
                                               tune)
from train.training.onnx_io import load_run
from train.training.trainer import train


@pytest.fixture
def flatten_config(tiny_config):
    for branch in ("image", "map"):
        tiny_config["model"][branch]["pooling"] = "flatten"
    tiny_config["model"]["map"]["quarter_turns"] = {"invariant": 4, "sign": 2}
    tiny_config["loss"]["turn_weight"] = 1.0
    return tiny_config


def test_banked_features_through_the_projections_give_the_branches_descriptors(flatten_config):
    torch.manual_seed(0)
    model = EmbeddingModel.build(flatten_config).eval()
    crops = torch.rand(6, 3, 16, 16) * 255
    with torch.no_grad():
        image = project(model.image, trunk_features(model.image, crops))
        turned = project(model.map, map_trunk_features(model.map, crops))
        torch.testing.assert_close(image, model.image(crops), atol=0.05, rtol=0)
        torch.testing.assert_close(turned, model.map(crops), atol=0.05, rtol=0)
    # float16 features, yet the descriptors of different crops stay far apart
    assert (turned[0] - turned[1]).norm() > 1.0
    # A plain branch describes each turn: the descriptors of the turned crops.
    flatten_config["model"]["map"]["quarter_turns"] = None
    plain = EmbeddingModel.build(flatten_config).eval()
    with torch.no_grad():
        each = project(plain.map, map_trunk_features(plain.map, crops))
        for k in range(4):
            torch.testing.assert_close(each[k], plain.map(turn_crops(crops, k)), atol=0.05, rtol=0)


def test_the_last_block_trained_gives_the_same_descriptors_from_its_own_bank(flatten_config):
    torch.manual_seed(0)
    model = EmbeddingModel.build(flatten_config).eval()
    crops = torch.rand(6, 3, 16, 16) * 255
    with torch.no_grad():
        torch.testing.assert_close(project(model.map, map_trunk_features(model.map, crops, 1), 1),
                                   model.map(crops), atol=0.05, rtol=0)
        assert trunk_features(model.image, crops, 1).shape[1:] != trunk_features(model.image, crops).shape[1:]
    with pytest.raises(ValueError, match="trainable_blocks 4"):
        trunk_features(model.image, crops, 4)


def test_an_average_pooled_branch_is_refused(tiny_config):
    model = EmbeddingModel.build(tiny_config).eval()
    with pytest.raises(ValueError, match="flatten"):
        trunk_features(model.image, torch.rand(2, 3, 16, 16) * 255)


@pytest.mark.parametrize("map_turns, blocks", [("derived", 0), ("described", 0), ("derived", 1)])
def test_tuning_lowers_the_loss_and_changes_only_the_trained_layers(flatten_config, tmp_path, map_turns, blocks):
    if map_turns == "described":  # a plain map branch: the turned crops' own descriptors
        flatten_config["model"]["map"]["quarter_turns"] = None
    start = tmp_path / "start"
    train({**flatten_config, "loss": {**flatten_config["loss"], "turn_weight": 0.0}}, start)
    before = torch.load(start / "checkpoint.pt", weights_only=False)["model"]
    config = {**flatten_config, "projection_tuning": {"bank_batches": 2, "trainable_blocks": blocks},
              "train": {**flatten_config["train"], "init_from": str(start), "steps": 40,
                        "lr": 1e-2, "warmup_steps": 1, "log_every": 10, "val_every": 20,
                        "checkpoint_every": 20}}
    out = tmp_path / "tuned"
    last = tune(config, out)
    assert int(last["step"]) == 40 and last["val_top1"] != ""
    _, model, steps = load_run(out)  # what train.export reads
    assert steps == 40
    after = model.state_dict()
    changed = {name for name in before if not torch.equal(before[name], after[name])}
    projections = {f"{b}.projection.{p}" for b in ("image", "map") for p in ("weight", "bias")}
    last_block = {name for name in before if ".features.layers.3." in name and not name.endswith(("running_mean",
                  "running_var", "num_batches_tracked"))}  # the tiny trunk: stem conv, ReLU, two blocks
    assert changed == (projections | last_block if blocks else projections)
    with open(out / "log.csv") as f:
        losses = [float(row["loss"]) for row in csv.DictReader(f)]
    assert losses[-1] < losses[0]
    assert len(torch.load(out / BANK_NAME, weights_only=False)["images"]) == 2
    # Rerunning the finished command resumes at its end and changes nothing.
    assert int(tune(config, out)["step"]) == 40
    torch.testing.assert_close(load_run(out)[1].state_dict(), after)


@pytest.mark.parametrize("change, message", [
    ({"train": {"init_from": None}}, "train.init_from"),
    ({"projection_tuning": {"bank_batches": 0}}, "bank_batches must be ≥ 1"),
    ({"model": {"image": {"pooling": "average"}}}, "model.image.pooling must be flatten"),
    ({"projection_tuning": {"trainable_blocks": -1}}, "trainable_blocks must be ≥ 0"),
])
def test_a_run_that_cannot_tune_is_refused_before_anything_is_written(flatten_config, tmp_path,
                                                                      change, message):
    config = {**flatten_config, "projection_tuning": {"bank_batches": 2, "trainable_blocks": 0},
              "train": {**flatten_config["train"], "init_from": str(tmp_path / "start")}}
    for section, values in change.items():
        for key, value in values.items():
            if isinstance(value, dict):
                config[section] = {**config[section], key: {**config[section][key], **value}}
            else:
                config[section] = {**config[section], key: value}
    out = tmp_path / "tuned"
    with pytest.raises(SystemExit, match=message):
        tune(config, out)
    assert not out.exists()
