"""Warm start from an exported embedding (``image.onnx`` + ``map_fp32.onnx``), for when the run
that trained it is gone: only the export ships (models/). The map branch is read from the float
file: map.onnx is int8 when map_fp32.onnx is beside it (train.embedding.export), and is the float
branch itself in an export without it.

The export folds every BatchNorm into the convolution before it (W' = W·γ/σ, b' = β − γ·μ/σ), so
each branch's ONNX Conv nodes, in graph order, are its ``conv_bn`` pairs in forward order (a
residual block's convolutions, then its shortcut's). Each pair gets the folded weight, and its
BatchNorm is set to give the same output in training as in evaluation: running statistics and γ
from the folded convolution's output on a training batch, β = that mean + b'. In evaluation the
branch is then the export exactly; in training it starts as the export on a batch like that one.

The other tensors (the projection) are copied where their shape matches, as a warm start from a
run directory does (train.training.trainer.warm_start): a branch at another input size, whose
flattened feature map is larger, keeps the export's convolutions and starts a fresh projection."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import numpy_helper
from torch import nn

from .export import BRANCHES, MAP_FP32
from .model import EmbeddingModel


def folded_convolutions(path: Path) -> tuple[list[tuple[np.ndarray, np.ndarray]], dict]:
    """The (weight, bias) of every Conv node in graph order, and the other initializers."""
    graph = onnx.load(path).graph
    tensors = {t.name: numpy_helper.to_array(t) for t in graph.initializer}
    convs = []
    for node in graph.node:
        if node.op_type == "Conv":
            if node.input[1] not in tensors:
                raise ValueError(f"{path}: Conv {node.name} has no float weight (a quantised branch: "
                                 f"start from the float export, {MAP_FP32})")
            if len(node.input) != 3:
                raise ValueError(f"{path}: a Conv without a folded bias ({node.name})")
            convs.append((tensors.pop(node.input[1]), tensors.pop(node.input[2])))
    return convs, tensors


def conv_bn_pairs(branch: nn.Module) -> list[tuple[nn.Conv2d, nn.BatchNorm2d]]:
    """Every convolution followed by its BatchNorm (train.embedding.model.conv_bn), in forward order."""
    modules = list(branch.features.modules())
    pairs = [(conv, norm) for conv, norm in zip(modules, modules[1:])
             if isinstance(conv, nn.Conv2d) and isinstance(norm, nn.BatchNorm2d)]
    if len(pairs) != sum(isinstance(m, nn.Conv2d) for m in modules):
        raise ValueError("only branches whose every convolution is followed by a BatchNorm "
                         "can start from an export")
    return pairs


@torch.no_grad()
def load_branch(branch: nn.Module, path: Path, views: torch.Tensor) -> list[str]:
    """Loads ``path`` into ``branch``; returns the names of the tensors left as initialised
    (shape differs from the export's)."""
    convs, rest = folded_convolutions(path)
    pairs = conv_bn_pairs(branch)
    if len(convs) != len(pairs):
        raise ValueError(f"{path}: {len(convs)} convolutions, the configured branch has {len(pairs)}")
    for (weight, bias), (conv, norm) in zip(convs, pairs):
        if tuple(weight.shape) != tuple(conv.weight.shape):
            raise ValueError(f"{path}: a convolution of shape {weight.shape} where the configured "
                             f"branch has {tuple(conv.weight.shape)}")
        conv.weight.copy_(torch.from_numpy(weight.copy()))
        # Identity BatchNorm plus the folded bias: the branch is now the export in eval mode.
        norm.running_mean.zero_(), norm.running_var.fill_(1.0 - norm.eps)
        norm.weight.fill_(1.0), norm.bias.copy_(torch.from_numpy(bias.copy()))
    target = dict(branch.named_parameters()) | dict(branch.named_buffers())
    fresh = []
    for name, tensor in rest.items():
        if name not in target:
            raise ValueError(f"{path}: initializer {name} {tensor.shape} has no match in the branch")
        if tuple(target[name].shape) != tuple(tensor.shape):
            fresh.append(name)
        else:
            target[name].copy_(torch.from_numpy(tensor.copy()))
    # Each folded convolution's output statistics on a training batch (eval mode: the export's).
    stats, hooks = {}, []
    for conv, norm in pairs:
        hooks.append(conv.register_forward_hook(
            lambda module, args, out, norm=norm: stats.__setitem__(
                norm, (out.mean(dim=(0, 2, 3)), out.var(dim=(0, 2, 3), unbiased=False)))))
    training = branch.training
    branch.eval()(views)
    for hook in hooks:
        hook.remove()
    branch.train(training)
    for _, norm in pairs:
        mean, var = stats[norm]
        norm.running_mean.copy_(mean), norm.running_var.copy_(var)
        norm.weight.copy_(torch.sqrt(var + norm.eps))
        norm.bias.add_(mean)
    return fresh


def load_export(model: EmbeddingModel, directory: Path, images: torch.Tensor,
                maps: torch.Tensor) -> list[str]:
    """Every weight of ``model`` from the export in ``directory`` whose shape matches; ``images``
    and ``maps``: a training batch (raw 0–255 RGB) for the BatchNorm statistics. Returns the
    tensors left as initialised, as ``branch.name``."""
    fresh = []
    for name, views in (("image", images), ("map", maps)):
        path = directory / BRANCHES[name]
        if name == "map" and (directory / MAP_FP32).is_file():
            path = directory / MAP_FP32
        if not path.is_file():
            raise FileNotFoundError(f"{path} does not exist")
        fresh += [f"{name}.{tensor}" for tensor in load_branch(getattr(model, name), path, views)]
    return fresh
