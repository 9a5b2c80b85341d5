"""The task interface of the shared training loop and the registry of tasks: a config's ``task``
key (absent: the embedding) names the module (:data:`TASK_MODULES`) whose ``TASK`` supplies the
network, its data, loss, validation and config defaults."""
from __future__ import annotations

import importlib
from pathlib import Path
from typing import Callable

import torch

from ..core.config import merge, parse_overrides, read_config_file


class Task:
    """What the shared training loop needs from one kind of network. A task module
    (:data:`TASK_MODULES`) defines a subclass and an instance ``TASK``.

    ``defaults``: the full config defaults of the task (a YAML config overrides a subset; unknown
    keys are rejected). The loop reads ``seed`` and, from ``train``: steps, lr, schedule,
    warmup_steps, min_lr_ratio, weight_decay, bf16, channels_last, threads, log_every,
    checkpoint_every, val_every. ``metrics``: the validation columns of log.csv → their legend
    in curves.png (fractions, plotted in %)."""

    name: str
    defaults: dict
    metrics: dict[str, str]
    metrics_axis = "%"
    loss_label = "loss"

    def train_data(self, config: dict):
        """The training data the sampler draws from (loaded once per process)."""
        raise NotImplementedError

    def build(self, config: dict) -> torch.nn.Module:
        raise NotImplementedError

    def sampler(self, data, config: dict, seed: int):
        """An object with ``sample() → batch``, ``state_dict()`` and ``load_state_dict()``
        (exact resume)."""
        raise NotImplementedError

    def samples_per_step(self, config: dict) -> int:
        raise NotImplementedError

    def forward(self, net: torch.nn.Module, batch: dict, device: torch.device,
                channels_last: bool):
        """The network's output on ``batch`` (run under autocast when bf16 is on)."""
        raise NotImplementedError

    def loss(self, model: torch.nn.Module, output, batch: dict,
             device: torch.device) -> torch.Tensor:
        raise NotImplementedError

    def load_export(self, model: torch.nn.Module, directory: Path, sampler,
                    config: dict) -> list[str]:
        """Every weight of ``model`` from the task's export in ``directory`` (``train.init_from``
        naming an export instead of a run) whose shape matches; ``sampler``: the training
        sampler, for statistics the export no longer holds (it is restored afterwards).
        Returns the names of the tensors left as initialised."""
        raise ValueError(f"a {self.name} run cannot start from an export; name a run directory")

    def validator(self, config: dict) -> Callable[[torch.nn.Module], dict[str, float]]:
        """Prepares the validation data once; the returned function scores the model (eval
        mode is set by the caller) with one value per ``metrics`` column."""
        raise NotImplementedError


def to_input(batch: torch.Tensor, channels_last: bool) -> torch.Tensor:
    return batch.contiguous(memory_format=torch.channels_last) if channels_last else batch


# The embedding first: configs without a ``task`` key train it.
TASK_MODULES = {"embedding": "train.embedding.task", "terrain": "train.terrain.task",
                "detector": "train.detection.task"}
DEFAULT_TASK = "embedding"


def task_by_name(name: str) -> Task:
    if name not in TASK_MODULES:
        raise ValueError(f"unknown task {name!r} (known: {', '.join(TASK_MODULES)})")
    return importlib.import_module(TASK_MODULES[name]).TASK


def task_of(config: dict) -> Task:
    return task_by_name(config.get("task", DEFAULT_TASK))


def load_task_config(path: str | Path, overrides: list[str] | None = None) -> dict:
    """A run config: the YAML (on its ``base``, train.core.config.read_config_file) merged onto
    the defaults of its ``task`` (the embedding's
    :data:`train.core.config.DEFAULTS` when there is no ``task`` key), then ``overrides``."""
    raw = read_config_file(path)
    name = raw.get("task", DEFAULT_TASK)
    if name == DEFAULT_TASK:
        raw.pop("task", None)  # the embedding's configs carry no task key
    return merge(merge(task_by_name(name).defaults, raw), parse_overrides(overrides or []))
