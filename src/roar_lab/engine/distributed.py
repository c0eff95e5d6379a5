"""Multi-process training under ``torchrun``: process group, DDP wrapping, sharded sampling, gathers.

``torchrun`` sets ``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR`` and ``MASTER_PORT``; the
process group uses gloo on CPU and nccl on CUDA. Every function here is the identity (or a no-op) in
a single process.
"""

from __future__ import annotations

import atexit
import math
import os
from dataclasses import dataclass
from typing import Any, Iterator

import torch
import torch.distributed as dist
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import Sampler

from .seeding import derive_seed, seeded_rng


@dataclass(frozen=True)
class DistributedEnv:
    """This process's place in the job, as ``torchrun`` describes it."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @classmethod
    def from_environ(cls) -> "DistributedEnv":
        return cls(rank=int(os.environ.get("RANK", 0)),
                   world_size=int(os.environ.get("WORLD_SIZE", 1)),
                   local_rank=int(os.environ.get("LOCAL_RANK", 0)))

    @property
    def is_distributed(self) -> bool:
        return self.world_size > 1


def is_active() -> bool:
    """Whether a process group with more than one process is running."""
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def init_process_group(env: DistributedEnv, device: torch.device) -> None:
    """Join the job's process group (gloo on CPU, nccl on CUDA) unless already joined."""
    if not env.is_distributed or dist.is_initialized():
        return
    backend = "nccl" if device.type == "cuda" else "gloo"
    dist.init_process_group(backend, rank=env.rank, world_size=env.world_size)
    atexit.register(_destroy_process_group)


def _destroy_process_group() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()


def barrier() -> None:
    if is_active():
        dist.barrier()


class _TrainingStep(nn.Module):
    """Routes DDP's forward to ``training_step`` so that DDP synchronises its gradients."""

    def __init__(self, module: nn.Module) -> None:
        super().__init__()
        self.module = module

    def forward(self, batch: Any, batch_idx: int) -> Any:
        return self.module.training_step(batch, batch_idx)


def wrap_training_step(module: nn.Module, device: torch.device,
                       find_unused_parameters: bool) -> DistributedDataParallel:
    """A DDP model whose call ``model(batch, batch_idx)`` runs ``module.training_step``."""
    device_ids = [device.index] if device.type == "cuda" else None
    return DistributedDataParallel(_TrainingStep(module), device_ids=device_ids,
                                   find_unused_parameters=find_unused_parameters)


def broadcast_buffers(module: nn.Module) -> None:
    """Copy rank 0's buffers (e.g. batch-norm statistics) to every rank."""
    if is_active():
        for buffer in module.buffers():
            dist.broadcast(buffer, src=0)


def all_ranks_true(flag: bool, device: torch.device) -> bool:
    """Whether ``flag`` holds on every rank."""
    if not is_active():
        return flag
    value = torch.tensor([int(flag)], device=device)
    dist.all_reduce(value, op=dist.ReduceOp.MIN)
    return bool(value.item())


def all_gather_objects(value: Any) -> list:
    """Every rank's ``value`` (picklable), in rank order."""
    if not is_active():
        return [value]
    gathered = [None] * dist.get_world_size()
    dist.all_gather_object(gathered, value)
    return gathered


def all_gather(data: Any) -> Any:
    """Tensors from every rank concatenated along dim 0 (sizes may differ between ranks).

    Lists, tuples and dicts of tensors are gathered element-wise; a 0-d tensor becomes a
    (world_size,) tensor. In a single process ``data`` comes back unchanged.
    """
    if not is_active():
        return data
    if isinstance(data, dict):
        return {key: all_gather(value) for key, value in data.items()}
    if isinstance(data, (list, tuple)):
        return type(data)(all_gather(value) for value in data)
    return _all_gather_tensor(data)


def _all_gather_tensor(tensor: torch.Tensor) -> torch.Tensor:
    tensor = tensor.contiguous().reshape(1) if tensor.dim() == 0 else tensor.contiguous()
    length = torch.tensor([tensor.shape[0]], device=tensor.device)
    lengths = [torch.zeros_like(length) for _ in range(dist.get_world_size())]
    dist.all_gather(lengths, length)
    longest = int(max(lengths).item())
    padded = tensor.new_zeros((longest, *tensor.shape[1:]))
    padded[: tensor.shape[0]] = tensor
    pieces = [torch.empty_like(padded) for _ in lengths]
    dist.all_gather(pieces, padded)
    return torch.cat([piece[: int(n.item())] for piece, n in zip(pieces, lengths)])


class DistributedSamplerWrapper(Sampler):
    """Any sampler (or batch sampler), with epochs that are a function of (seed, epoch), sharded.

    Each epoch the wrapped sampler is iterated once under generators seeded from (seed, epoch) (its
    own ``generator`` and ``set_epoch`` included), so every rank sees the same order and a redone
    epoch the same items. Rank r takes items r, r + R, r + 2R, ... With ``pad`` (training), the list
    is first padded with its first items to a multiple of R so that every rank gets as many items;
    without it (sharded evaluation) every item is used exactly once. With one replica it only fixes
    the epoch's order.
    """

    def __init__(self, sampler: Sampler | Any, seed: int, num_replicas: int = 1, rank: int = 0,
                 pad: bool = True) -> None:
        self.sampler = sampler
        self.seed = seed
        self.num_replicas = num_replicas
        self.rank = rank
        self.pad = pad
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __iter__(self) -> Iterator:
        return iter(self._epoch_items())

    def __len__(self) -> int:
        count = len(self.sampler)
        if self.pad:
            return math.ceil(count / self.num_replicas)
        return len(range(self.rank, count, self.num_replicas))

    def _epoch_items(self) -> list:
        seed = derive_seed(self.seed, self.epoch, "sampler")
        with seeded_rng(seed):
            _reseed_own_generators(self.sampler, seed)
            if hasattr(self.sampler, "set_epoch"):
                self.sampler.set_epoch(self.epoch)
            items = list(self.sampler)
        if self.pad and items:
            missing = -len(items) % self.num_replicas
            items += (items * math.ceil(missing / len(items)))[:missing]
        return items[self.rank::self.num_replicas]


def _reseed_own_generators(sampler: Any, seed: int) -> None:
    """Seed a sampler's own ``generator`` (and that of the sampler a batch sampler wraps)."""
    for part in (sampler, getattr(sampler, "sampler", None)):
        generator = getattr(part, "generator", None)
        if isinstance(generator, torch.Generator):
            generator.manual_seed(seed)
