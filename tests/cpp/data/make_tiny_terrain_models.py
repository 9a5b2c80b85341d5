"""Export the tiny terrain classifier and object detector used by the C++ tests
(tests/cpp/data/tiny_terrain.onnx, tests/cpp/data/tiny_detector.onnx).

Same contract as models/terrain.onnx and models/detector.onnx (docs/model_format.md,
"Second-paper models"): input `image` N x 3 x 32 x 32 float RGB 0-255, 2 m per pixel, output
stride 4 (8 x 8 cells of 8 m). Hand-set weights instead of training, so that the tests know
what the models must answer: each cell averages its 4 x 4 input pixels (colour c in [0, 1]),
- terrain, output `probabilities` (softmax over building, vegetation, water, other): logits
  10 (R - G - B), 10 (G - R - B), 10 (B - R - G) and 2, so red is building, green vegetation,
  blue water, and dark or grey "other";
- detector, output `heatmap` (one class, building) = sigmoid(20 (R - G - B) - 10): ~1 on a red
  cell, ~0 elsewhere, threshold 0.5; a second output `sizes` (2 x 8 x 8) stands for the box
  sizes C++ ignores.
Run: .venv/bin/python tests/cpp/data/make_tiny_terrain_models.py
"""
import os
import sys
import warnings

import onnx
import torch
import torch.nn as nn
import torch.nn.functional as F

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "..", "python"))
from train.training.onnx_io import remove_identity_nodes  # noqa: E402

INPUT_PX, STRIDE, MPP = 32, 4, 2.0
COLOUR = torch.tensor([[10.0, -10.0, -10.0], [-10.0, 10.0, -10.0], [-10.0, -10.0, 10.0]])


def cell_colour(image: torch.Tensor) -> torch.Tensor:
    return F.avg_pool2d(image / 255.0, STRIDE)


class Terrain(nn.Module):
    def __init__(self):
        super().__init__()
        self.logits = nn.Conv2d(3, 4, 1)
        with torch.no_grad():
            self.logits.weight.copy_(torch.cat([COLOUR, torch.zeros(1, 3)]).view(4, 3, 1, 1))
            self.logits.bias.copy_(torch.tensor([0.0, 0.0, 0.0, 2.0]))

    def forward(self, image):
        return torch.softmax(self.logits(cell_colour(image)), dim=1)


class Detector(nn.Module):
    def __init__(self):
        super().__init__()
        self.heat = nn.Conv2d(3, 1, 1)
        self.sizes = nn.Conv2d(3, 2, 1)
        with torch.no_grad():
            self.heat.weight.copy_((2.0 * COLOUR[0]).view(1, 3, 1, 1))
            self.heat.bias.fill_(-10.0)
            self.sizes.weight.fill_(1.0)
            self.sizes.bias.fill_(0.0)

    def forward(self, image):
        c = cell_colour(image)
        return torch.sigmoid(self.heat(c)), self.sizes(c)


def export(model: nn.Module, name: str, outputs: list[str], metadata: dict[str, str]) -> None:
    path = os.path.join(HERE, name)
    axes = {"image": {0: "n"}, **{o: {0: "n"} for o in outputs}}
    with warnings.catch_warnings():  # the TorchScript exporter is deprecated; OpenCV needs it
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(model.eval(), torch.zeros(1, 3, INPUT_PX, INPUT_PX), path, dynamo=False,
                          opset_version=17, input_names=["image"], output_names=outputs, dynamic_axes=axes)
    m = remove_identity_nodes(onnx.load(path))
    common = {"aerloc.input_px": str(INPUT_PX), "aerloc.channel_order": "RGB", "aerloc.input_range": "0-255",
              "aerloc.metres_per_pixel": f"{MPP:g}", "aerloc.footprint_m": f"{INPUT_PX * MPP:g}",
              "aerloc.output_stride_px": str(STRIDE), "aerloc.model_version": "tiny-test-model"}
    onnx.helper.set_model_props(m, {**common, **metadata})
    onnx.checker.check_model(m)
    onnx.save(m, path)
    print(path, os.path.getsize(path), "bytes, ops:", sorted({n.op_type for n in m.graph.node}))


export(Terrain(), "tiny_terrain.onnx", ["probabilities"],
       {"aerloc.kind": "terrain", "aerloc.classes": "building,vegetation,water,other",
        "aerloc.patch_px": str(STRIDE), "aerloc.decoding_sha256": "0" * 64})
export(Detector(), "tiny_detector.onnx", ["heatmap", "sizes"],
       {"aerloc.kind": "detector", "aerloc.object_classes": "building", "aerloc.detection_threshold": "0.5"})
