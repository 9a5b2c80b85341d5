"""The detector network (a compact CenterNet: centre heatmap per class + box per cell), its
training targets and loss, and the decoding of its output into boxes."""
from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..embedding.model import BasicBlock, conv_bn


STRIDE = 4  # stem (stride 2) + first stage (stride 2): an output cell is 4 × 4 input pixels
OBJECT_CLASSES = ("building",)


class Detector(nn.Module):
    """A small ResNet down to stride 4·2^(S−1), a top-down path (nearest upsampling + lateral
    1×1, as a feature pyramid) back to stride 4, then two 1×1 heads: centre heatmap logits per
    class and a box (dx, dy, log w, log h in cells) per cell. Raw 0–255 RGB in; the
    normalisation is inside the graph like the other exported models."""

    def __init__(self, config: dict, classes: int = 1, box_weight: float = 1.0):
        super().__init__()
        self.box_weight = box_weight
        widths, head = config["widths"], config["head_width"]
        if len(config["blocks"]) != len(widths) - 1:
            raise ValueError("model.blocks needs one entry per stage (len(widths) − 1)")
        self.register_buffer("mean", torch.tensor(config["mean"]).view(1, 3, 1, 1) * 255)
        self.register_buffer("std", torch.tensor(config["std"]).view(1, 3, 1, 1) * 255)
        self.stem = nn.Sequential(conv_bn(3, widths[0], 3, 2), nn.ReLU(inplace=True))
        stages, channels = [], widths[0]
        for width, count in zip(widths[1:], config["blocks"]):
            blocks = [BasicBlock(channels, width, 2)]
            blocks += [BasicBlock(width, width, 1) for _ in range(count - 1)]
            stages.append(nn.Sequential(*blocks))
            channels = width
        self.stages = nn.ModuleList(stages)
        self.laterals = nn.ModuleList(nn.Conv2d(width, head, 1) for width in widths[1:])
        self.smooth = nn.Sequential(nn.Conv2d(head, head, 3, padding=1), nn.ReLU(inplace=True))
        self.heatmap = nn.Conv2d(head, classes, 1)
        self.box = nn.Conv2d(head, 4, 1)
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")
                if module.bias is not None:
                    nn.init.zeros_(module.bias)
        # CenterNet's prior: every cell starts at p ≈ 0.01, so the many negatives do not
        # swamp the first steps of the focal loss.
        nn.init.normal_(self.heatmap.weight, std=0.001)
        nn.init.constant_(self.heatmap.bias, -math.log(99.0))
        nn.init.normal_(self.box.weight, std=0.001)

    def raw(self, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(heatmap logits N×K×h×w, box N×4×h×w: dx, dy, log w, log h, all in cells)."""
        x = self.stem((rgb - self.mean) / self.std)
        features = []
        for stage in self.stages:
            x = stage(x)
            features.append(x)
        top = self.laterals[-1](features[-1])
        for lateral, feature in zip(reversed(self.laterals[:-1]), reversed(features[:-1])):
            top = F.interpolate(top, scale_factor=2.0, mode="nearest") + lateral(feature)
        top = self.smooth(top)
        return self.heatmap(top), self.box(top)

    def forward(self, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """In eval mode the exported contract: ``heatmap`` N×K×h×w in [0, 1] and ``box``
        N×4×h×w, channels (dx, dy, w, h) in input pixels: the box centre is the cell centre +
        (dx, dy). In training mode :meth:`raw`, what the loss takes (and what a
        DistributedDataParallel wrapper must return)."""
        logits, box = self.raw(rgb)
        if self.training:
            return logits, box
        if logits.dtype != torch.float32:  # bf16 under autocast; the fp32 export emits no Cast
            logits, box = logits.float(), box.float()
        return torch.sigmoid(logits), torch.cat([box[:, :2], box[:, 2:].exp()], 1) * STRIDE


# --- targets ------------------------------------------------------------------------------

def encode_targets(boxes: list[np.ndarray], ignore: list[np.ndarray], input_px: int,
                   sigma_factor: float, min_sigma: float) -> dict[str, torch.Tensor]:
    """Dense CenterNet targets for a batch. ``boxes[i]``: (M, 4) x0, y0, x1, y1 in input
    pixels (pixel-edge coordinates) of the objects of crop i; ``ignore[i]``: boxes whose cells
    take no negative loss (objects the crop shows only in part, see :func:`crop_objects`).

    heatmap (N, 1, h, w): at each object's centre cell 1, around it a Gaussian of σ =
    max(min_sigma, sigma_factor × mean box side) cells; elementwise max over objects.
    box (N, 4, h, w) and box_mask (N, h, w): regression targets (dx, dy: box centre − cell
    centre; log w, log h; all in cells) at the centre cells only. ignore (N, 1, h, w)."""
    cells = input_px // STRIDE
    n = len(boxes)
    heatmap = torch.zeros(n, 1, cells, cells)
    box = torch.zeros(n, 4, cells, cells)
    box_mask = torch.zeros(n, cells, cells, dtype=torch.bool)
    ignore_mask = torch.zeros(n, 1, cells, cells, dtype=torch.bool)
    grid = torch.arange(cells, dtype=torch.float32)
    for i, (objects, skipped) in enumerate(zip(boxes, ignore)):
        for x0, y0, x1, y1 in np.asarray(skipped, dtype=np.float64).reshape(-1, 4) / STRIDE:
            ignore_mask[i, 0, int(y0):math.ceil(y1), int(x0):math.ceil(x1)] = True
        objects = torch.as_tensor(np.asarray(objects, dtype=np.float32).reshape(-1, 4)) / STRIDE
        if not len(objects):
            continue
        cx, cy = (objects[:, 0] + objects[:, 2]) / 2, (objects[:, 1] + objects[:, 3]) / 2
        w, h = objects[:, 2] - objects[:, 0], objects[:, 3] - objects[:, 1]
        col = cx.floor().clamp(0, cells - 1)
        row = cy.floor().clamp(0, cells - 1)
        sigma = torch.clamp(sigma_factor * (w + h) / 2, min=min_sigma)
        gauss = torch.exp(-((grid.view(1, 1, -1) - col.view(-1, 1, 1)) ** 2
                            + (grid.view(1, -1, 1) - row.view(-1, 1, 1)) ** 2)
                          / (2 * sigma.view(-1, 1, 1) ** 2))
        heatmap[i, 0] = gauss.amax(0)
        r, c = row.long(), col.long()
        box[i, :, r, c] = torch.stack([cx - (col + 0.5), cy - (row + 0.5),
                                       w.clamp(min=0.25).log(), h.clamp(min=0.25).log()])
        box_mask[i, r, c] = True
    return {"heatmap": heatmap, "box": box, "box_mask": box_mask, "ignore": ignore_mask}


def detection_loss(logits: torch.Tensor, box: torch.Tensor, targets: dict,
                   box_weight: float) -> dict[str, torch.Tensor]:
    """CenterNet's loss: penalty-reduced pixel-wise focal loss on the heatmap (α = 2, β = 4;
    Zhou et al. 2019, eq. 1) plus ``box_weight`` × L1 on (dx, dy, log w, log h) at the centre
    cells, both averaged over the objects of the batch. Negative cells inside an ignored box
    contribute nothing."""
    logits, box = logits.float(), box.float()
    target = targets["heatmap"]
    positive = target >= 1.0
    log_p, log_not_p = F.logsigmoid(logits), F.logsigmoid(-logits)
    p = torch.sigmoid(logits)
    pos_term = ((1 - p) ** 2 * log_p)[positive].sum()
    negative = ~positive & ~targets["ignore"]
    neg_term = ((1 - target) ** 4 * p ** 2 * log_not_p)[negative].sum()
    count = positive.sum().clamp(min=1)
    focal = -(pos_term + neg_term) / count
    mask = targets["box_mask"]
    regression = (box.permute(0, 2, 3, 1)[mask] - targets["box"].permute(0, 2, 3, 1)[mask])
    box_l1 = regression.abs().sum() / count
    return {"loss": focal + box_weight * box_l1, "focal": focal.detach(), "box_l1": box_l1.detach()}


# --- decoding and metrics -------------------------------------------------------------------

def heatmap_peaks(heatmap: torch.Tensor, threshold: float) -> torch.Tensor:
    """Boolean N×K×h×w: cells that are the maximum of their 3×3 neighbourhood with a value
    ≥ ``threshold``, the rule the C++ side counts by (docs/model_format.md)."""
    pooled = F.max_pool2d(heatmap, 3, stride=1, padding=1)
    return (heatmap == pooled) & (heatmap >= threshold)


def decode(heatmap: torch.Tensor, box: torch.Tensor, threshold: float) -> list[np.ndarray]:
    """Per image, (M, 5) detections (score, x0, y0, x1, y1 in input pixels) of class 0,
    sorted by decreasing score, from the exported outputs."""
    peaks = heatmap_peaks(heatmap[:, :1], threshold)[:, 0]
    detections = []
    for i in range(len(heatmap)):
        rows, cols = torch.nonzero(peaks[i], as_tuple=True)
        score = heatmap[i, 0, rows, cols]
        dx, dy, w, h = box[i, :, rows, cols]
        cx, cy = (cols + 0.5) * STRIDE + dx, (rows + 0.5) * STRIDE + dy
        found = torch.stack([score, cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 1)
        detections.append(found[torch.argsort(score, descending=True, stable=True)].double().numpy())
    return detections
