"""ONNX export pieces every task shares: loading a training run, exporting a network the way
OpenCV 4.6 loads it, the metadata contract of docs/model_format.md, file hashes. The task
exporters build on it: train.export (the embedding's two branches and the export CLI),
train.terrain and train.detector (the second paper's dense models)."""
from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

import onnx
import torch

from ..core.config import CONFIG_NAME
from ..terrain.classes import decoding_sha256
from .task import load_task_config, task_by_name
from .trainer import CHECKPOINT_NAME


class ExportError(RuntimeError):
    pass


def load_run(run_dir: Path, task_name: str = "embedding") -> tuple[dict, torch.nn.Module, int]:
    """(config, the task's model in eval mode with the checkpoint's weights, trained steps) of a
    training run of task ``task_name`` (train.train's tasks: embedding, terrain, detector)."""
    if not run_dir.is_dir():
        raise ExportError(f"run directory {run_dir} does not exist")
    for name in (CONFIG_NAME, CHECKPOINT_NAME):
        if not (run_dir / name).is_file():
            raise ExportError(f"{run_dir / name} is missing")
    config = load_task_config(run_dir / CONFIG_NAME)
    if config.get("task", "embedding") != task_name:
        raise ExportError(f"{run_dir} is not a {task_name} run (task {config.get('task', 'embedding')!r})")
    state = torch.load(run_dir / CHECKPOINT_NAME, map_location="cpu", weights_only=False)
    model = task_by_name(task_name).build(config)
    model.load_state_dict(state["model"])
    return config, model.eval(), state["step"]


def remove_identity_nodes(model: onnx.ModelProto) -> onnx.ModelProto:
    """OpenCV 4.6 rejects Identity nodes (toolchain.md); the exporter emits them when equal
    constants are merged. An Identity of an initializer becomes a copy of that initializer;
    any other Identity is bypassed by renaming its output to its input."""
    graph = model.graph
    initializers = {init.name: init for init in graph.initializer}
    outputs = {o.name for o in graph.output}
    for node in [n for n in graph.node if n.op_type == "Identity"]:
        source, target = node.input[0], node.output[0]
        if source in initializers:
            copy = onnx.TensorProto()
            copy.CopyFrom(initializers[source])
            copy.name = target
            graph.initializer.append(copy)
            initializers[target] = copy
        elif target in outputs:  # keep the graph output's name: its producer writes it directly
            for other in graph.node:
                other.output[:] = [target if o == source else o for o in other.output]
                if other is not node:
                    other.input[:] = [target if i == source else i for i in other.input]
        else:
            for other in graph.node:
                other.input[:] = [source if i == target else i for i in other.input]
        graph.node.remove(node)
    return model


def weights_version(model: torch.nn.Module) -> str:
    """16 hex digits identifying a model's trained weights (for the embedding: both branches;
    docs/model_format.md)."""
    digest = hashlib.sha256()
    for name, tensor in sorted(model.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]


def dense_model_metadata(kind: str, input_px: int, metres_per_pixel: float, mean, std, stride_px: int,
                         version: str) -> dict[str, str]:
    """The keys the terrain classifier and the object detector share (docs/model_format.md,
    "Second-paper models"); each adds its own."""
    return {
        "aerloc.kind": kind,
        "aerloc.input_px": str(input_px),
        "aerloc.channel_order": "RGB",
        "aerloc.input_range": "0-255",
        "aerloc.mean": ",".join(f"{v:g}" for v in mean),
        "aerloc.std": ",".join(f"{v:g}" for v in std),
        "aerloc.metres_per_pixel": f"{metres_per_pixel:g}",
        "aerloc.footprint_m": f"{input_px * metres_per_pixel:g}",
        "aerloc.output_stride_px": str(stride_px),
        "aerloc.decoding_sha256": decoding_sha256(),
        "aerloc.model_version": version,
    }


def read_metadata(path: Path) -> dict[str, str]:
    """The ``aerloc.*`` metadata of an exported ONNX file (empty when it has none)."""
    model = onnx.load(str(path), load_external_data=False)
    return {entry.key: entry.value for entry in model.metadata_props}


def export_branch(branch: torch.nn.Module, input_name: str, input_px: int, path: Path,
                  metadata: dict[str, str], output_names: tuple[str, ...] = ("descriptor",)) -> None:
    """Export one network (N×3×S×S input ``input_name``, outputs ``output_names``, dynamic
    batch) the way OpenCV 4.6 loads it, with ``metadata`` as metadata_props."""
    dummy = torch.zeros(1, 3, input_px, input_px)
    # The TorchScript exporter is deprecated, but its single-file opset-17 output is what
    # OpenCV 4.6 loads (toolchain.md).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(branch, (dummy,), str(path), input_names=[input_name],
                          output_names=list(output_names),
                          dynamic_axes={name: {0: "batch"} for name in (input_name, *output_names)},
                          dynamo=False, opset_version=17)
    model = remove_identity_nodes(onnx.load(str(path)))
    onnx.helper.set_model_props(model, metadata)
    onnx.checker.check_model(model)
    onnx.save(model, str(path))


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()
