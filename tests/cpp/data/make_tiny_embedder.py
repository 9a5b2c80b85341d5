"""Export the tiny, untrained embedder used by the C++ tests (tests/cpp/data/tiny_embedder.onnx).

Same interface as models/image.onnx: input `image` N x 3 x 64 x 64 float RGB 0-255,
output `descriptor` N x 16 with L2 norm 32. Random weights (fixed seed): the tests only need a
deterministic, location- and orientation-sensitive function of the image.
Run: /tmp/venv_probe/bin/python tests/cpp/data/make_tiny_embedder.py
"""
import os
import onnx
import torch
import torch.nn as nn
import torch.nn.functional as F


class Tiny(nn.Module):
    def __init__(self):
        super().__init__()
        self.c1 = nn.Conv2d(3, 8, 5, stride=4, padding=2)    # 64 -> 16
        self.c2 = nn.Conv2d(8, 8, 3, stride=2, padding=1)    # 16 -> 8
        self.fc = nn.Linear(8 * 4 * 4, 16)

    def forward(self, image):
        x = (image - 128.0) / 64.0
        x = F.relu(self.c1(x))
        x = F.relu(self.c2(x))
        x = F.avg_pool2d(x, 2)                                # 8 -> 4, keeps the layout
        x = torch.flatten(x, 1)
        return F.normalize(self.fc(x), dim=1) * 32.0


torch.manual_seed(1234)
model = Tiny().eval()
here = os.path.dirname(os.path.abspath(__file__))
path = os.path.join(here, "tiny_embedder.onnx")
torch.onnx.export(model, torch.zeros(1, 3, 64, 64), path, dynamo=False, opset_version=17,
                  input_names=["image"], output_names=["descriptor"],
                  dynamic_axes={"image": {0: "n"}, "descriptor": {0: "n"}})
m = onnx.load(path)
ops = sorted({n.op_type for n in m.graph.node})
assert "Identity" not in ops, ops
print(path, os.path.getsize(path), "bytes, ops:", ops)
