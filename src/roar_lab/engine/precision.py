"""Numeric precision of training: float32, or bf16 / fp16 autocast on CUDA (fp16 with a GradScaler).

On a CPU the mixed modes are ignored with a warning and the run stays in float32: CPU autocast is
slow on most CPUs and the point of these modes is GPU throughput.
"""

from __future__ import annotations

import contextlib
import warnings
from typing import Iterable

import torch

PRECISIONS = {"32": None, "bf16-mixed": torch.bfloat16, "16-mixed": torch.float16}


class Precision:
    """Autocast, loss scaling and the optimiser step (with gradient clipping) for one precision."""

    def __init__(self, precision: str, device: torch.device) -> None:
        precision = str(precision)
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {sorted(PRECISIONS)}, got {precision!r}")
        self.dtype = PRECISIONS[precision]
        self.device_type = device.type
        if self.dtype is not None and device.type != "cuda":
            warnings.warn(f"precision={precision!r} is ignored on {device.type}: running in float32",
                          stacklevel=3)
            self.dtype = None
        use_scaler = self.dtype is torch.float16
        self.scaler = torch.amp.GradScaler(device.type) if use_scaler else None

    def autocast(self) -> contextlib.AbstractContextManager:
        if self.dtype is None:
            return contextlib.nullcontext()
        return torch.autocast(self.device_type, dtype=self.dtype)

    def backward(self, loss: torch.Tensor) -> None:
        (self.scaler.scale(loss) if self.scaler else loss).backward()

    def optimizer_step(self, optimizer: torch.optim.Optimizer, parameters: Iterable[torch.nn.Parameter],
                       gradient_clip_val: float | None) -> None:
        """Unscale (fp16), clip the gradients' total norm to ``gradient_clip_val``, then step."""
        if self.scaler:
            self.scaler.unscale_(optimizer)
        if gradient_clip_val is not None:
            torch.nn.utils.clip_grad_norm_(list(parameters), gradient_clip_val)
        if self.scaler:
            self.scaler.step(optimizer)
            self.scaler.update()
        else:
            optimizer.step()

    def state_dict(self) -> dict | None:
        return self.scaler.state_dict() if self.scaler else None

    def load_state_dict(self, state: dict | None) -> None:
        if self.scaler and state:
            self.scaler.load_state_dict(state)
