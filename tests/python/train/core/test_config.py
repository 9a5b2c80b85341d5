"""train.core.config and the shipped configurations (paper, cpu, skeleton, v3–v6)."""
import pytest
import torch

from train.core.config import CONFIG_DIR, DEFAULTS, load_config, merge, parse_overrides, read_config_file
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


def test_a_config_says_only_what_it_changes_from_its_base(tmp_path):
    (tmp_path / "a.yaml").write_text("seed: 3\ndata: {views: 4, input_px: 96}\ntrain: {steps: 10}\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\ndata: {views: 6}\n")
    (tmp_path / "c.yaml").write_text("base: b.yaml\ntrain: {steps: 20}\n")
    config = load_config(tmp_path / "c.yaml")
    assert config["seed"] == 3 and config["data"]["input_px"] == 96  # from a, two files down
    assert config["data"]["views"] == 6 and config["train"]["steps"] == 20  # the nearer file wins
    assert config["data"]["locations"] == DEFAULTS["data"]["locations"]  # what no file says
    assert "base" not in read_config_file(tmp_path / "c.yaml")


def test_a_base_chain_that_returns_to_itself_or_names_no_file_is_refused(tmp_path):
    (tmp_path / "a.yaml").write_text("base: b.yaml\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\n")
    with pytest.raises(ValueError, match="returns to itself"):
        load_config(tmp_path / "a.yaml")
    (tmp_path / "c.yaml").write_text("base: [a.yaml]\n")
    with pytest.raises(ValueError, match="base must be a file name"):
        load_config(tmp_path / "c.yaml")
    (tmp_path / "d.yaml").write_text("base: missing.yaml\n")
    with pytest.raises(FileNotFoundError):
        load_config(tmp_path / "d.yaml")


def test_v6_is_v3_at_96_px_from_the_v3_export_with_the_camera_residual():
    v3, v6 = (load_config(CONFIG_DIR / f"{name}.yaml") for name in ("v3", "v6"))
    assert v6["model"] == v3["model"] and v6["loss"] == v3["loss"]
    assert (v6["data"]["input_px"], v6["data"]["downsample"]) == (96, 1)
    assert v6["data"]["camera_residual"]["enabled"] and not v3["data"]["camera_residual"]["enabled"]
    assert {k: v for k, v in v6["data"].items() if k not in ("input_px", "downsample", "camera_residual")} == \
        {k: v for k, v in v3["data"].items() if k not in ("input_px", "downsample", "camera_residual")}
    assert (v6["train"]["steps"], v6["train"]["lr"], v6["train"]["init_from"]) == (2000, 5e-4, "out/v3_models")
