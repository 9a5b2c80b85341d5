import warnings

import numpy as np
import onnx
import onnxruntime
import pytest
import torch
import torch.nn.functional as F

from train.core.config import CONFIG_DIR, load_config
from train.embedding.efficientnet import (EfficientNetLite0, conv, drop_first, load_pretrained_state,
                                          weights_path)
from train.embedding.model import EmbeddingModel, parameter_count


def test_the_package_weights_load_strictly_into_the_full_network():
    net = EfficientNetLite0(classifier=True)
    result = net.load_state_dict(load_pretrained_state(), strict=True)
    assert not result.missing_keys and not result.unexpected_keys
    assert set(net.state_dict()) == set(load_pretrained_state())
    assert parameter_count(net) == 4_652_008   # EfficientNet-Lite0 with its 1000-class _fc
    assert weights_path().name == "efficientnet-lite0-57934424.pth"


@pytest.mark.parametrize("stages,head,channels,side", [
    (7, True, 1280, 3), (7, False, 320, 3), (6, False, 192, 3), (5, False, 112, 6)])
def test_truncated_extractors_have_their_shapes_and_load_their_part(stages, head, channels, side):
    net = EfficientNetLite0(stages, head, pretrained=True).eval()
    assert net.out_channels == channels
    assert net(torch.rand(2, 3, 96, 96)).shape == (2, channels, side, side)
    state = load_pretrained_state()
    for name, tensor in net.state_dict().items():
        torch.testing.assert_close(tensor, state[name])


def test_pretrained_features_differ_from_a_random_init():
    torch.manual_seed(0)
    x = (torch.rand(2, 3, 64, 64) * 255 - 127) / 128
    random_net, pretrained = EfficientNetLite0().eval(), EfficientNetLite0(pretrained=True).eval()
    with torch.no_grad():
        a, b = random_net(x), pretrained(x)
    assert a.shape == b.shape == (2, 1280, 2, 2)
    assert (a - b).abs().mean() > 0.1 * b.abs().mean()
    torch.testing.assert_close(pretrained._bn0.running_var, load_pretrained_state()["_bn0.running_var"])


def test_strided_convolutions_pad_like_tensorflow_same_on_even_sides():
    torch.manual_seed(0)
    for kernel in (3, 5):
        layer = conv(4, 4, kernel, 2, groups=4)
        x = torch.randn(1, 4, 12, 12)
        lead, total = (kernel - 2) // 2, kernel - 2
        reference = F.conv2d(F.pad(x, (lead, total - lead, lead, total - lead)), layer.weight,
                             stride=2, groups=4)
        torch.testing.assert_close(drop_first(layer(x)), reference)


def test_bad_truncation_is_refused():
    with pytest.raises(RuntimeError, match="head"):
        EfficientNetLite0(stages=6, head=True)
    with pytest.raises(RuntimeError, match="stages"):
        EfficientNetLite0(stages=8)


def test_branch_selects_the_backbone_by_config():
    config = load_config(CONFIG_DIR / "effnet.yaml")
    model = EmbeddingModel.build(config)
    assert isinstance(model.image.features, EfficientNetLite0)
    skeleton = EmbeddingModel.build(load_config(CONFIG_DIR / "skeleton.yaml"))
    assert not isinstance(skeleton.image.features, EfficientNetLite0)


@pytest.mark.parametrize("px", [64, 96])
def test_onnx_export_matches_torch_and_uses_no_clip_or_pad(tmp_path, px):
    config = load_config(None, ["model.image.backbone=efficientnet_lite0",
                                "model.image.pretrained=true", "model.image.head=false"])
    branch = EmbeddingModel.build(config).image.eval()
    path = tmp_path / "image.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(branch, (torch.zeros(1, 3, px, px),), str(path), input_names=["image"],
                          output_names=["descriptor"], dynamo=False, opset_version=17,
                          dynamic_axes={"image": {0: "batch"}, "descriptor": {0: "batch"}})
    ops = [node.op_type for node in onnx.load(str(path)).graph.node]
    # OpenCV 4.6 rejects opset-17 Clip with min/max inputs (ReLU6) and Pad with computed pads;
    # the one Clip left is F.normalize's, which OpenCV fuses into its Normalize layer.
    assert "Pad" not in ops and "BatchNormalization" not in ops and ops.count("Clip") == 1
    rgb = torch.rand(4, 3, px, px, generator=torch.Generator().manual_seed(1)) * 255
    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (onnx_out,) = session.run(None, {"image": rgb.numpy()})
    with torch.no_grad():
        expected = branch(rgb).numpy()
    assert np.abs(onnx_out - expected).max() <= 1e-4
    assert np.linalg.norm(expected[0] - expected[1]) > 1.0
