"""The terrain classifier (:class:`TerrainNet`): unpadded convolutions only, so the same weights
classify one 28×28 patch or a whole crop densely (docs/model_format.md)."""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .classes import CLASSES
from .patches import DENSE_PAD_PX


class TerrainNet(nn.Module):
    """The paper's Fig. 2 CNN made fully convolutional: conv5 → max-pool 2 → conv3 → max-pool 2
    → conv5 (the dense layer over the remaining 5×5) → 1×1 classifier, batch norm and ReLU
    after each convolution, dropout before the classifier. Unpadded, so the receptive field is
    the 28×28 patch; input raw 0–255 RGB, normalised inside."""

    def __init__(self, config: dict, classes: int = len(CLASSES)):
        super().__init__()
        model = config["model"]
        w1, w2, w3 = model["widths"]
        self.register_buffer("mean", torch.tensor(model["mean"]).view(1, 3, 1, 1) * 255)
        self.register_buffer("std", torch.tensor(model["std"]).view(1, 3, 1, 1) * 255)
        self.conv1, self.bn1 = nn.Conv2d(3, w1, 5, bias=False), nn.BatchNorm2d(w1)
        self.conv2, self.bn2 = nn.Conv2d(w1, w2, 3, bias=False), nn.BatchNorm2d(w2)
        self.conv3, self.bn3 = nn.Conv2d(w2, w3, 5, bias=False), nn.BatchNorm2d(w3)
        self.dropout = nn.Dropout(model["dropout"])
        self.classifier = nn.Conv2d(w3, classes, 1)

    def forward(self, image: torch.Tensor, dense: bool = True) -> torch.Tensor:
        """Logits: (N, C, 1, 1) for 28×28 patches with ``dense=False``; (N, C, S/4, S/4) for
        S×S crops with ``dense=True`` (S a multiple of 4)."""
        x = (image - self.mean) / self.std
        pad = DENSE_PAD_PX if dense else 0
        x = F.relu(self.bn1(F.conv2d(x, self.conv1.weight, None, padding=pad)))
        x = F.max_pool2d(x, 2)
        x = F.max_pool2d(F.relu(self.bn2(self.conv2(x))), 2)
        x = F.relu(self.bn3(self.conv3(x)))
        return self.classifier(self.dropout(x))


class TerrainProbabilities(nn.Module):
    """The exported graph: dense class probabilities (softmax over C) of a camera crop."""

    def __init__(self, net: TerrainNet):
        super().__init__()
        self.net = net

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.net(image, dense=True), dim=1)


@torch.no_grad()
def predict_patches(net: TerrainNet, patches: torch.Tensor, chunk: int = 1024) -> np.ndarray:
    return torch.cat([net(patches[i:i + chunk], dense=False).argmax(1).flatten()
                      for i in range(0, len(patches), chunk)]).numpy()
