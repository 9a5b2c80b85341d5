"""train.train: the single-process run (resumable, exact), and a real 2-process
DistributedDataParallel job under torchrun (gloo on CPU) on the tiny synthetic config."""
import csv
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.python.train.conftest import REPO_ROOT
from train.core.config import save_config
from train.embedding.model import EmbeddingModel
from train.training import trainer as train_module
from train.training.distributed import parameter_checksum
from train.training.trainer import train

RUN_FILES = {"config.yaml", "checkpoint.pt", "log.csv", "curves.png"}


def saved_checksum(run: Path, config: dict) -> str:
    model = EmbeddingModel.build(config)
    model.load_state_dict(torch.load(run / "checkpoint.pt", weights_only=False)["model"])
    return parameter_checksum(model)


def log_rows(run: Path) -> list[dict]:
    with open(run / "log.csv") as f:
        return list(csv.DictReader(f))


def test_an_interrupted_run_resumes_exactly(tiny_config, tmp_path, capsys):
    whole, split = tmp_path / "whole", tmp_path / "split"
    last = train(tiny_config, whole)
    assert int(last["step"]) == 4 and last["val_top1"] != ""
    assert {p.name for p in whole.iterdir()} == RUN_FILES

    assert train(tiny_config, split, until_step=2)["step"] == 2
    assert torch.load(split / "checkpoint.pt", weights_only=False)["step"] == 2
    train(tiny_config, split)
    assert "resuming" in capsys.readouterr().err
    assert saved_checksum(split, tiny_config) == saved_checksum(whole, tiny_config)
    assert [r["loss"] for r in log_rows(split)] == [r["loss"] for r in log_rows(whole)]
    assert "ranks" not in torch.load(whole / "checkpoint.pt", weights_only=False)

    other = dict(tiny_config, seed=1)
    with pytest.raises(SystemExit, match="different config"):
        train(other, whole)


def test_cli_rejects_a_missing_config_and_a_bad_until_step(tmp_path):
    with pytest.raises(SystemExit, match="train: error: config .* not found"):
        train_module.main(["--config", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "r")])
    save_config({"seed": 0}, tmp_path)
    with pytest.raises(SystemExit, match="--until-step must be"):
        train_module.main(["--config", str(tmp_path / "config.yaml"), "--out", str(tmp_path / "r"),
                           "--until-step", "0"])


def torchrun(config_path: Path, out: Path, *extra: str) -> str:
    """Run train.train in 2 gloo processes; returns stderr (rank lines, progress bar)."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    for key in ("RANK", "WORLD_SIZE", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        env.pop(key, None)
    result = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
         "-m", "train.train", "--config", str(config_path), "--out", str(out), *extra],
        cwd=REPO_ROOT / "python", env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stderr


def rank_lines(stderr: str) -> dict[int, tuple[int, int, str]]:
    """{rank: (step, sampling seed, parameter checksum)} from each rank's closing line."""
    found = re.findall(r"rank (\d+)/2: step (\d+), sampling seed (\d+), parameter checksum (\w+)",
                       stderr)
    return {int(r): (int(step), int(seed), checksum) for r, step, seed, checksum in found}


def test_torchrun_two_ranks_stay_in_sync_and_resume(tiny_config, tmp_path):
    config = dict(tiny_config, train=dict(tiny_config["train"], threads=1))
    config_path = save_config(config, tmp_path / "cfg")

    whole = tmp_path / "ddp"
    ranks = rank_lines(torchrun(config_path, whole))
    assert set(ranks) == {0, 1}
    (step0, seed0, sum0), (step1, seed1, sum1) = ranks[0], ranks[1]
    assert step0 == step1 == 4 and seed0 == config["seed"] and seed1 != seed0
    assert sum0 == sum1 == saved_checksum(whole, config)       # in sync, and rank 0 saved it
    assert {p.name for p in whole.iterdir()} == RUN_FILES      # only rank 0 wrote, no leftovers
    rows = log_rows(whole)
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4] and rows[-1]["val_top1"] != ""
    state = torch.load(whole / "checkpoint.pt", weights_only=False)
    assert state["world_size"] == 2 and len(state["ranks"]) == 2
    assert state["ranks"][0]["sampler"] != state["ranks"][1]["sampler"]

    # Rank 1 saw other pairs: with the same data on both ranks, averaged gradients would equal
    # a single process's and so would the weights.
    single = tmp_path / "single"
    train(config, single)
    assert saved_checksum(single, config) != sum0

    split = tmp_path / "ddp_split"
    first = rank_lines(torchrun(config_path, split, "--until-step", "2"))
    assert first[0][0] == first[1][0] == 2
    stderr = torchrun(config_path, split)
    assert stderr.count("resuming") == 1 and "from step 2" in stderr
    resumed = rank_lines(stderr)
    assert resumed[0][2] == resumed[1][2] == sum0                # exactly the uninterrupted job
    assert saved_checksum(split, config) == sum0
    assert [r["loss"] for r in log_rows(split)] == [r["loss"] for r in rows]


def test_warm_start_copies_matching_tensors_and_initialises_the_rest(tiny_config, tmp_path, capsys):
    source = tmp_path / "source"
    train(tiny_config, source)
    trained = torch.load(source / "checkpoint.pt", weights_only=False)["model"]
    tiny_config["model"]["map"]["pooling"] = "flatten"   # another projection shape
    model = EmbeddingModel.build(tiny_config)
    fresh_projection = model.map.projection.weight.detach().clone()
    copied = train_module.warm_start(model, source)
    state = model.state_dict()
    assert copied == len(state) - 1
    torch.testing.assert_close(state["image.projection.weight"], trained["image.projection.weight"])
    torch.testing.assert_close(state["map.features.layers.0.0.weight"],
                               trained["map.features.layers.0.0.weight"])
    torch.testing.assert_close(state["map.projection.weight"], fresh_projection)
    assert "map.projection.weight" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="does not exist"):
        train_module.warm_start(model, tmp_path / "nowhere")
