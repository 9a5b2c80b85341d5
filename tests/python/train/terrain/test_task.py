"""train.terrain.task: metrics, and the task under the shared trainer (resume, log, learning,
one-line errors)."""
import csv

import numpy as np
import pytest
import torch

from train.core.config import CONFIG_DIR
from train.terrain.network import TerrainNet
from train.terrain.task import accuracy_summary, confusion_matrix
from train.training import trainer as train_module
from train.training.distributed import parameter_checksum
from train.training.task import load_task_config
from train.training.trainer import train



def test_accuracy_summary_from_a_known_confusion():
    labels = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2, 3])
    predictions = np.array([0, 0, 1, 1, 1, 2, 2, 0, 2, 3])
    confusion = confusion_matrix(labels, predictions)
    assert confusion[0].tolist() == [2, 1, 0, 0, 0] and confusion[2].tolist() == [1, 0, 3, 0, 0]
    summary = accuracy_summary(confusion)
    assert summary["accuracy"] == pytest.approx(0.8)
    assert summary["per_class"]["other"]["accuracy"] == pytest.approx(2 / 3)
    assert summary["per_class"]["building"]["precision"] == pytest.approx(2 / 3)
    assert summary["per_class"]["water"]["accuracy"] is None      # absent from the truth
    assert summary["mean_class_accuracy"] == pytest.approx((2 / 3 + 1 + 0.75 + 1) / 4)


def log_rows(run):
    with open(run / "log.csv") as f:
        return list(csv.DictReader(f))


def saved_checksum(run, config):
    net = TerrainNet(config)
    net.load_state_dict(torch.load(run / "checkpoint.pt", weights_only=False)["model"])
    return parameter_checksum(net)


def test_terrain_task_trains_resumes_and_logs_under_the_shared_trainer(skeleton, tmp_path):
    whole, split = tmp_path / "whole", tmp_path / "split"
    last = train(skeleton, whole)
    assert int(last["step"]) == 4 and last["val_accuracy"] != ""
    assert {p.name for p in whole.iterdir()} == {"config.yaml", "checkpoint.pt", "log.csv",
                                                 "curves.png"}
    assert list(log_rows(whole)[0]) == ["step", "loss", "lr", "samples_per_s", "elapsed_s",
                                        "val_accuracy", "val_mean_class_accuracy"]
    assert load_task_config(whole / "config.yaml") == skeleton
    train(skeleton, split, until_step=2)
    train(skeleton, split)
    assert saved_checksum(split, skeleton) == saved_checksum(whole, skeleton)
    assert [r["loss"] for r in log_rows(split)] == [r["loss"] for r in log_rows(whole)]


def test_terrain_task_learns_the_synthetic_classes(skeleton, tmp_path):
    config = load_task_config(CONFIG_DIR / "terrain_skeleton.yaml",
                              [f"data.root={skeleton['data']['root']}",
                               f"data.cache_dir={skeleton['data']['cache_dir']}",
                               "train.steps=100", "train.val_every=100", "data.batch=8",
                               "train.lr=0.003", "model.widths=[16, 16, 32]",
                               "train.val_per_tile=40"])
    last = train(config, tmp_path / "run")
    assert float(last["val_accuracy"]) > 0.7    # chance: about 0.2


def test_unknown_task_and_bad_keys_are_one_line_errors(tmp_path):
    (tmp_path / "bad.yaml").write_text("task: segmentation\n")
    with pytest.raises(SystemExit, match="unknown task 'segmentation'"):
        train_module.main(["--config", str(tmp_path / "bad.yaml"), "--out", str(tmp_path / "r")])
    (tmp_path / "typo.yaml").write_text("task: terrain\ndata: {crop: 60}\n")
    with pytest.raises(SystemExit, match="unknown config key 'crop'"):
        train_module.main(["--config", str(tmp_path / "typo.yaml"), "--out", str(tmp_path / "r")])
