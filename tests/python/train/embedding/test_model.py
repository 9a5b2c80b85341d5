import pytest
import torch
import torch.nn.functional as F

from train.core.config import CONFIG_DIR, load_config
from train.embedding.model import (EmbeddingModel, ResNet, parameter_count, recall_at_fraction,
                                   true_match_ranks)


def test_descriptors_have_shape_n_by_d_and_norm_radius(tiny_config):
    model = EmbeddingModel.build(tiny_config).eval()
    rgb = torch.rand(5, 3, 16, 16) * 255
    output = model(rgb, rgb)
    for branch in ("image", "map"):
        assert output[branch].shape == (5, 16)
        torch.testing.assert_close(output[branch].norm(dim=1), torch.full((5,), 32.0))


@pytest.mark.parametrize("name,image_params,map_params", [
    ("skeleton", 1.23e6, 1.23e6),
    ("v3", 1.29e6, 1.29e6),        # the skeleton's + a 4·4·256 → 16 projection
    ("paper", 23.54e6, 11.18e6),   # ResNet50 / ResNet18 + Linear to 16-D
])
def test_shipped_configs_build_the_intended_networks(name, image_params, map_params):
    model = EmbeddingModel.build(load_config(CONFIG_DIR / f"{name}.yaml"))
    assert parameter_count(model.image) == pytest.approx(image_params, rel=0.01)
    assert parameter_count(model.map) == pytest.approx(map_params, rel=0.01)


def test_resnet18_and_resnet50_feature_extractor_sizes():
    widths = [64, 128, 256, 512]
    resnet18 = ResNet("basic", 64, 7, True, widths, [2, 2, 2, 2])
    resnet50 = ResNet("bottleneck", 64, 7, True, widths, [3, 4, 6, 3])
    # torchvision without the fc layer: 11,176,512 and 23,508,032
    assert parameter_count(resnet18) == pytest.approx(11.18e6, rel=0.01)
    assert parameter_count(resnet50) == pytest.approx(23.51e6, rel=0.01)
    assert resnet18.out_channels == 512 and resnet50.out_channels == 2048
    assert resnet50(torch.rand(1, 3, 64, 64)).shape == (1, 2048, 2, 2)


def test_normalisation_happens_inside_the_branch(tiny_config):
    tiny_config["model"]["map"]["mean"] = [0.2, 0.4, 0.6]
    tiny_config["model"]["map"]["std"] = [0.1, 0.2, 0.3]
    branch = EmbeddingModel.build(tiny_config).map.eval()
    rgb = torch.rand(3, 3, 16, 16) * 255
    mean = torch.tensor([0.2, 0.4, 0.6]).view(1, 3, 1, 1)
    std = torch.tensor([0.1, 0.2, 0.3]).view(1, 3, 1, 1)
    with torch.no_grad():
        by_hand = branch.projection(branch.features((rgb / 255 - mean) / std).mean(dim=(2, 3)))
        torch.testing.assert_close(branch(rgb), F.normalize(by_hand, dim=1) * 32)
    assert {"mean", "std"} <= set(branch.state_dict())   # buffers travel with the weights


def test_loss_and_metrics_interface(tiny_config):
    model = EmbeddingModel.build(tiny_config)
    rgb = torch.rand(8, 3, 16, 16) * 255
    output = model(rgb, rgb)
    loss = model.loss(output, torch.arange(4).repeat_interleave(2))
    loss.backward()
    assert loss.ndim == 0 and model.image.projection.weight.grad is not None
    descriptors = torch.randn(200, 16)
    assert model.metrics({"image": descriptors, "map": descriptors}) == {"top1%": 1.0,
                                                                          "top5%": 1.0}


def test_true_match_ranks_counts_strictly_closer_maps():
    image = torch.tensor([[0.0], [10.0], [20.0]])
    maps = torch.tensor([[0.0], [19.0], [10.0]])    # query 1's match is 9 away, map 2 is 0 away
    torch.testing.assert_close(true_match_ranks(image, maps), torch.tensor([0, 1, 1]))
    assert recall_at_fraction(torch.tensor([0, 1, 1]), 0.34) == pytest.approx(1 / 3)


def test_flatten_pooling_keeps_the_layout_that_average_pooling_discards(tiny_config):
    """Average pooling is invariant to where features lie (a turned street grid pools to the
    same vector); flatten is not. Same feature map, cells mirrored: only flatten differs."""
    torch.manual_seed(0)
    rgb = torch.rand(2, 3, 16, 16) * 255
    distances = {}
    for pooling in ("average", "flatten"):
        tiny_config["model"]["image"]["pooling"] = pooling
        branch = EmbeddingModel.build(tiny_config).image.eval()
        with torch.no_grad():
            features = branch.features((rgb - branch.mean) / branch.std)
            mirrored = torch.flip(features, dims=(2, 3))
            pool = (lambda f: f.mean(dim=(2, 3))) if pooling == "average" else (lambda f: f.flatten(1))
            distances[pooling] = (branch.projection(pool(features))
                                  - branch.projection(pool(mirrored))).norm()
    assert distances["average"] < 1e-4 < distances["flatten"]


def test_flatten_projection_is_sized_by_the_input_and_leaves_bn_statistics_alone(tiny_config):
    tiny_config["model"]["map"]["pooling"] = "flatten"
    model = EmbeddingModel.build(tiny_config)
    # The tiny config's 16 px input → a 4×4 final map of 16 channels.
    assert model.map.projection.in_features == 16 * 4 * 4
    assert model.image.projection.in_features == 16
    bn = next(m for m in model.map.features.modules() if isinstance(m, torch.nn.BatchNorm2d))
    assert int(bn.num_batches_tracked) == 0 and model.map.features.training


def test_unknown_pooling_is_refused(tiny_config):
    tiny_config["model"]["image"]["pooling"] = "max"
    with pytest.raises(ValueError, match="pooling"):
        EmbeddingModel.build(tiny_config)
