"""Two-branch embedding network of paper §IV.A: an image branch and a map branch, each a ResNet
feature extractor, global average pooling and a Linear projection to D dimensions, scaled onto
the sphere of radius 32. Each branch takes raw 0–255 RGB and normalises inside ``forward`` so
the exported ONNX graphs need no preprocessing (docs/conventions.md)."""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .efficientnet import EfficientNetLite0
from .loss import embedding_loss, own_turn_terms
from .quarter_turn import QuarterTurns, turn_crops


def conv_bn(in_ch: int, out_ch: int, kernel: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(in_ch, out_ch, kernel, stride, kernel // 2, bias=False),
                         nn.BatchNorm2d(out_ch))


class BasicBlock(nn.Module):
    """Two 3×3 convolutions (ResNet18/34)."""

    expansion = 1

    def __init__(self, in_ch: int, width: int, stride: int):
        super().__init__()
        out_ch = width * self.expansion
        self.residual = nn.Sequential(conv_bn(in_ch, width, 3, stride), nn.ReLU(inplace=True),
                                      conv_bn(width, out_ch, 3))
        self.shortcut = (conv_bn(in_ch, out_ch, 1, stride)
                         if stride != 1 or in_ch != out_ch else nn.Identity())

    def forward(self, x):
        return F.relu(self.residual(x) + self.shortcut(x))


class Bottleneck(BasicBlock):
    """1×1 reduce, 3×3 (strided, as torchvision's ResNet v1.5), 1×1 expand ×4 (ResNet50+)."""

    expansion = 4

    def __init__(self, in_ch: int, width: int, stride: int):
        nn.Module.__init__(self)
        out_ch = width * self.expansion
        self.residual = nn.Sequential(conv_bn(in_ch, width, 1), nn.ReLU(inplace=True),
                                      conv_bn(width, width, 3, stride), nn.ReLU(inplace=True),
                                      conv_bn(width, out_ch, 1))
        self.shortcut = (conv_bn(in_ch, out_ch, 1, stride)
                         if stride != 1 or in_ch != out_ch else nn.Identity())


BLOCKS = {"basic": BasicBlock, "bottleneck": Bottleneck}


class ResNet(nn.Module):
    """ResNet feature extractor: stride-2 stem (optionally followed by a stride-2 max-pool),
    then stages of ``blocks[s]`` residual blocks of width ``widths[s]``; stage s > 0 halves
    the resolution. Output (N, out_channels, h, w)."""

    def __init__(self, block: str, stem_width: int, stem_kernel: int, stem_pool: bool,
                 widths: list[int], blocks: list[int]):
        super().__init__()
        block_type = BLOCKS[block]
        layers = [conv_bn(3, stem_width, stem_kernel, 2), nn.ReLU(inplace=True)]
        if stem_pool:
            layers.append(nn.MaxPool2d(3, 2, 1))
        channels = stem_width
        for stage, (width, count) in enumerate(zip(widths, blocks)):
            for index in range(count):
                stride = 2 if stage > 0 and index == 0 else 1
                layers.append(block_type(channels, width, stride))
                channels = width * block_type.expansion
        self.layers = nn.Sequential(*layers)
        self.out_channels = channels
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x):
        return self.layers(x)


def build_features(config: dict) -> nn.Module:
    """A branch's feature extractor by its ``backbone``: ``resnet`` (the default; keys block,
    stem_width, …) or ``efficientnet_lite0`` (keys pretrained, stages, head; train.embedding.efficientnet)."""
    backbone = config.get("backbone", "resnet")
    if backbone == "resnet":
        return ResNet(config["block"], config["stem_width"], config["stem_kernel"],
                      config["stem_pool"], config["widths"], config["blocks"])
    if backbone == "efficientnet_lite0":
        return EfficientNetLite0(config.get("stages", 7), config.get("head", True),
                                 config.get("pretrained", False))
    raise ValueError(f"unknown backbone {backbone!r} (resnet or efficientnet_lite0)")


POOLINGS = ("average", "flatten")


class EmbeddingBranch(nn.Module):
    """Raw 0–255 RGB (N, 3, S, S) → descriptor (N, D) with L2 norm ``radius``.

    ``pooling``: ``average`` (global average pooling, the skeleton's) discards where features
    lie, and with it most of what tells a place from itself turned by 90° or 180° (street grids
    look alike in every direction); ``flatten`` keeps the final S/8 × S/8 feature map's layout
    in the projection, so a turned view gives another descriptor (issue 13).

    ``quarter_turns`` (``{invariant: I, sign: S}``, optional): the branch describes the crop at
    its four quarter turns and projects them so that a turn acts on the descriptor by a fixed
    rotation (train.embedding.quarter_turn); it costs four passes per crop."""

    def __init__(self, config: dict, embedding_dim: int, radius: float, input_px: int):
        super().__init__()
        self.register_buffer("mean", torch.tensor(config["mean"]).view(1, 3, 1, 1) * 255)
        self.register_buffer("std", torch.tensor(config["std"]).view(1, 3, 1, 1) * 255)
        self.features = build_features(config)
        self.pooling = config["pooling"]
        if self.pooling not in POOLINGS:
            raise ValueError(f"pooling must be one of {POOLINGS}, not {self.pooling!r}")
        features = self.features.out_channels
        if self.pooling == "flatten":
            features *= self.feature_cells(input_px)
        self.projection = nn.Linear(features, embedding_dim)
        self.radius = radius
        self.quarter_turns = QuarterTurns.from_config(config.get("quarter_turns"), embedding_dim)

    @torch.no_grad()
    def feature_cells(self, input_px: int) -> int:
        """h·w of the final feature map for an input_px input (eval mode: no BN statistics)."""
        training = self.features.training
        shape = self.features.eval()(torch.zeros(1, 3, input_px, input_px)).shape
        self.features.train(training)
        return shape[2] * shape[3]

    def forward(self, rgb):
        if self.quarter_turns is None:
            x = self.unnormalised(rgb)
        else:
            turned = torch.cat([turn_crops(rgb, k) for k in range(4)])
            x = self.quarter_turns.project(self.unnormalised(turned).unflatten(0, (4, -1)))
        # F.normalize exports to ONNX ops OpenCV 4.6 loads (a sum()-based norm does not).
        return F.normalize(x, dim=1) * self.radius

    def unnormalised(self, rgb):
        """h: the projection of the features, before any quarter-turn projection and the sphere."""
        x = self.features((rgb - self.mean) / self.std)
        x = self.projection(x.mean(dim=(2, 3)) if self.pooling == "average" else x.flatten(1))
        if x.dtype != torch.float32:  # bf16 under autocast; the fp32 export emits no Cast
            x = x.float()
        return x


class EmbeddingModel(nn.Module):
    """The two branches plus the training loss (eq. 1) and retrieval metrics."""

    def __init__(self, config: dict):
        super().__init__()
        model = config["model"]
        input_px = config["data"]["input_px"]
        self.image = EmbeddingBranch(model["image"], model["embedding_dim"], model["radius"],
                                     input_px)
        self.map = EmbeddingBranch(model["map"], model["embedding_dim"], model["radius"], input_px)
        self.loss_config = config["loss"]

    @classmethod
    def build(cls, config: dict) -> "EmbeddingModel":
        return cls(config)

    def forward(self, images, maps) -> dict:
        return {"image": self.image(images), "map": self.map(maps)}

    def loss(self, output: dict, location: torch.Tensor) -> torch.Tensor:
        """Eq. 1 over the batch; map rows beyond the first len(location) are the sampler's
        rotation and shift negatives (data.TripletBatchSampler). ``output["turned_map"]``
        (3, M, D), optional: the descriptors of every map crop turned by 90°, 180° and 270°,
        described rather than derived (a map branch without quarter_turns)."""
        n, cfg = len(location), self.loss_config
        maps = output["map"]
        negatives = maps[n:]
        turned = output.get("turned_map")
        if turned is None and self.map.quarter_turns is not None:
            # Every map at its three other quarter turns, for free: f(Rᵏx) = Dᵏ f(x).
            turned = torch.stack([self.map.quarter_turns.act(maps, k) for k in (1, 2, 3)])
        if turned is not None:
            negatives = torch.cat([negatives, turned.flatten(0, 1)])
        loss = embedding_loss(maps[:n], output["image"], location, cfg["alpha"],
                              cfg["intra_weight"], cfg["reduction"], negative_map_desc=negatives)
        if cfg["turn_weight"]:
            if turned is None:
                raise ValueError("loss.turn_weight needs a map branch with quarter_turns "
                                 "(or the turned maps described)")
            loss = loss + cfg["turn_weight"] * own_turn_terms(
                maps[:n], output["image"], turned[:, :n], location, cfg["alpha"]).mean()
        return loss

    @staticmethod
    def metrics(output: dict, fractions=(0.01, 0.05)) -> dict:
        ranks = true_match_ranks(output["image"], output["map"])
        return {f"top{100 * f:g}%": recall_at_fraction(ranks, f) for f in fractions}


def true_match_ranks(image_desc: torch.Tensor, map_desc: torch.Tensor) -> torch.Tensor:
    """For pair i, the number of map descriptors strictly closer to image descriptor i than its
    own map descriptor i (0 = retrieved first). Computed in chunks to bound memory."""
    image_desc, map_desc = image_desc.double(), map_desc.double()
    ranks = []
    for start in range(0, len(image_desc), 1024):
        query = image_desc[start:start + 1024]
        dist = torch.cdist(query, map_desc)
        true = dist[torch.arange(len(query)), torch.arange(start, start + len(query))]
        ranks.append((dist < true[:, None]).sum(dim=1))
    return torch.cat(ranks)


def in_top_fraction(ranks: torch.Tensor, fraction: float) -> torch.Tensor:
    """Per query, whether its true match is among the first ``fraction`` × N retrieved (its
    1-based position ≤ fraction · N; the database holds one map per query)."""
    return ranks + 1 <= fraction * len(ranks)


def recall_at_fraction(ranks: torch.Tensor, fraction: float) -> float:
    """Share of queries whose true match is among the first ``fraction`` × N retrieved."""
    return in_top_fraction(ranks, fraction).double().mean().item()


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
