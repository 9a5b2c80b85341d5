"""Where a process stands in a torchrun job (RANK / WORLD_SIZE / LOCAL_RANK): the process group,
the per-rank sampling seed and a parameter checksum that shows the ranks stayed in sync."""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.distributed as dist


@dataclass
class Distributed:
    """Where this process stands in a torchrun job; the defaults are a plain single process."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))
    enabled: bool = False
    owns_group: bool = False

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def barrier(self) -> None:
        if self.enabled:
            dist.barrier()

    def mean(self, value: float) -> float:
        """The mean of ``value`` over the ranks."""
        if not self.enabled:
            return value
        tensor = torch.tensor([value], dtype=torch.float64, device=self.device)
        dist.all_reduce(tensor)
        return tensor.item() / self.world_size

    def gather(self, obj) -> list:
        """[obj of rank 0, obj of rank 1, …] (on every rank)."""
        if not self.enabled:
            return [obj]
        objects = [None] * self.world_size
        dist.all_gather_object(objects, obj)
        return objects

    def close(self) -> None:
        if self.owns_group:
            dist.destroy_process_group()


def distributed_from_env() -> Distributed:
    """A plain process unless torchrun's RANK and WORLD_SIZE are set; then join (or reuse) the
    process group: NCCL with one GPU per rank where CUDA is available, else gloo on CPU."""
    if "RANK" not in os.environ or "WORLD_SIZE" not in os.environ:
        return Distributed()
    rank, world_size = int(os.environ["RANK"]), int(os.environ["WORLD_SIZE"])
    local_rank = int(os.environ.get("LOCAL_RANK", 0))
    if torch.cuda.is_available():
        device, backend = torch.device("cuda", local_rank), "nccl"
        torch.cuda.set_device(device)
    else:
        device, backend = torch.device("cpu"), "gloo"
    owns_group = not dist.is_initialized()
    if owns_group:
        dist.init_process_group(backend)
    return Distributed(rank, world_size, local_rank, device, True, owns_group)


def sampling_seed(seed: int, rank: int) -> int:
    """The sampler seed of ``rank``: the config's seed for rank 0 (a plain run), an independent
    stream (NumPy SeedSequence spawn key) for every other rank."""
    if rank == 0:
        return seed
    return int(np.random.SeedSequence(seed, spawn_key=(rank,)).generate_state(1, np.uint64)[0]
               % 2**63)


def parameter_checksum(model: torch.nn.Module) -> str:
    """SHA-256 (16 hex digits) of every parameter's bytes: equal on every rank of a job that
    stayed in sync, and equal to that of the checkpoint rank 0 saved."""
    digest = hashlib.sha256()
    for name, parameter in model.named_parameters():
        digest.update(name.encode())
        digest.update(parameter.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]
