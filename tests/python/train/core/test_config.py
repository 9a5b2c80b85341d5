"""train.core.config and the shipped configurations (paper, cpu, skeleton)."""
import pytest
import torch

from train.core.config import CONFIG_DIR, DEFAULTS, load_config, merge, parse_overrides
from train.embedding.model import EmbeddingModel


def test_overrides_are_parsed_as_yaml_and_typos_are_rejected():
    assert parse_overrides(["train.steps=10", "loss.alpha=0.3", "data.scale_range=[1, 2]"]) == {
        "train": {"steps": 10}, "loss": {"alpha": 0.3}, "data": {"scale_range": [1, 2]}}
    with pytest.raises(KeyError, match="stpes"):
        merge(DEFAULTS, parse_overrides(["train.stpes=10"]))
    with pytest.raises(ValueError, match="key=value"):
        parse_overrides(["train.steps"])


def test_paper_config_is_the_papers_setting():
    config = load_config(CONFIG_DIR / "paper.yaml")
    image, map_ = config["model"]["image"], config["model"]["map"]
    # ResNet50 (bottleneck 3-4-6-3) for images, ResNet18 (basic 2-2-2-2) for maps, both with
    # the 64-wide stride-2 stem and max-pool of torchvision's ResNets
    assert (image["block"], image["blocks"]) == ("bottleneck", [3, 4, 6, 3])
    assert (map_["block"], map_["blocks"]) == ("basic", [2, 2, 2, 2])
    for branch in (image, map_):
        assert branch["widths"] == [64, 128, 256, 512] and branch["stem_pool"]
        assert (branch["stem_width"], branch["stem_kernel"]) == (64, 7)
    data, train = config["data"], config["train"]
    assert (data["input_px"], data["locations"], data["views"]) == (128, 25, 10)
    assert (data["shift_m"], data["scale_range"], data["yaw_jitter_deg"]) == (30.0, [0.707, 1.414], 5.0)
    assert (train["lr"], train["schedule"], train["steps"]) == (4e-5, "constant", 1_000_000)
    assert config["model"]["embedding_dim"] == 16 and config["model"]["radius"] == 32.0


def test_alpha_is_configurable_and_reaches_the_loss():
    config = load_config(CONFIG_DIR / "paper.yaml", ["loss.alpha=0.6"])
    assert config["loss"]["alpha"] == 0.6
    small = load_config(CONFIG_DIR / "skeleton.yaml")
    losses = []
    for alpha in (0.15, 0.6):
        model = EmbeddingModel.build(merge(small, {"loss": {"alpha": alpha}}))
        generator = torch.Generator().manual_seed(0)
        output = {"image": torch.randn(8, 16, generator=generator),
                  "map": torch.randn(8, 16, generator=generator)}
        losses.append(model.loss(output, torch.arange(4).repeat_interleave(2)).item())
    assert losses[0] != pytest.approx(losses[1])


def test_cpu_config_is_the_skeleton_recipe_sized_for_two_hours():
    cpu, skeleton = (load_config(CONFIG_DIR / f"{name}.yaml") for name in ("cpu", "skeleton"))
    # the same network and batch, hence the same step cost as the measured skeleton run
    assert cpu["model"] == skeleton["model"] and cpu["data"] == skeleton["data"]
    assert {k: v for k, v in cpu["train"].items() if k != "steps"} == \
        {k: v for k, v in skeleton["train"].items() if k != "steps"}
    # shipped skeleton: 4000 steps in 60.5 min of wall time (models/README.md)
    hours = cpu["train"]["steps"] * 60.5 * 60 / 4000 / 3600
    assert 1.8 < hours < 2.2
