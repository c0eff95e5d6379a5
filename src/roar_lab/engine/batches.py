"""Walking batch structures: tensors nested in dicts, lists, tuples, named tuples and dataclasses."""

from __future__ import annotations

import dataclasses
from typing import Any, Iterator

import torch


def move_to_device(batch: Any, device: torch.device | str) -> Any:
    """A copy of ``batch`` with every tensor moved to ``device``; other values are kept as they are."""
    if isinstance(batch, torch.Tensor):
        return batch.to(device, non_blocking=True)
    if isinstance(batch, dict):
        return type(batch)((key, move_to_device(value, device)) for key, value in batch.items())
    if isinstance(batch, tuple) and hasattr(batch, "_fields"):
        return type(batch)(*(move_to_device(value, device) for value in batch))
    if isinstance(batch, (list, tuple)):
        return type(batch)(move_to_device(value, device) for value in batch)
    if dataclasses.is_dataclass(batch) and not isinstance(batch, type):
        moved = {field.name: move_to_device(getattr(batch, field.name), device)
                 for field in dataclasses.fields(batch) if field.init}
        return dataclasses.replace(batch, **moved)
    return batch


def iter_tensors(batch: Any) -> Iterator[torch.Tensor]:
    """Every tensor in ``batch``, depth first, in field and key order."""
    if isinstance(batch, torch.Tensor):
        yield batch
    elif isinstance(batch, dict):
        for value in batch.values():
            yield from iter_tensors(value)
    elif isinstance(batch, (list, tuple)):
        for value in batch:
            yield from iter_tensors(value)
    elif dataclasses.is_dataclass(batch) and not isinstance(batch, type):
        for field in dataclasses.fields(batch):
            yield from iter_tensors(getattr(batch, field.name))


def leading_dimension(batch: Any) -> int:
    """The first dimension of the batch's first tensor that has one (1 when there is none)."""
    for tensor in iter_tensors(batch):
        if tensor.dim() > 0:
            return int(tensor.shape[0])
    return 1
