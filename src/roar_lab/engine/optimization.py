"""What ``configure_optimizers`` returns: an optimiser, or a dict with its learning-rate scheduler."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

INTERVALS = ("epoch", "step")


@dataclass
class Optimization:
    """An optimiser and an optional scheduler stepped every ``interval`` (on ``monitor`` if given)."""

    optimizer: torch.optim.Optimizer
    scheduler: Any = None
    interval: str = "epoch"
    monitor: str | None = None

    @classmethod
    def from_configured(cls, configured: Any) -> "Optimization":
        """Read ``optimizer`` or ``{"optimizer": ..., "lr_scheduler": scheduler or {"scheduler": ...,
        "interval": "epoch" | "step", "monitor": name}}``."""
        if isinstance(configured, torch.optim.Optimizer):
            return cls(configured)
        if not isinstance(configured, dict) or not isinstance(configured.get("optimizer"),
                                                              torch.optim.Optimizer):
            raise TypeError("configure_optimizers must return an optimizer or a dict with "
                            f"'optimizer' (and optionally 'lr_scheduler'), got {configured!r}")
        scheduler = configured.get("lr_scheduler")
        if not isinstance(scheduler, dict):
            return cls(configured["optimizer"], scheduler)
        optimization = cls(configured["optimizer"], scheduler["scheduler"],
                           scheduler.get("interval", "epoch"), scheduler.get("monitor"))
        if optimization.interval not in INTERVALS:
            raise ValueError(f"lr_scheduler interval must be one of {INTERVALS}, "
                             f"got {optimization.interval!r}")
        return optimization

    def step_scheduler(self, interval: str, metrics: dict[str, float]) -> None:
        """Step the scheduler if it runs at this ``interval``, on its monitored metric if any."""
        if self.scheduler is None or interval != self.interval:
            return
        if self.monitor is None:
            self.scheduler.step()
        elif self.monitor in metrics:
            self.scheduler.step(metrics[self.monitor])

    def state_dict(self) -> dict:
        return {"optimizer": self.optimizer.state_dict(),
                "lr_scheduler": self.scheduler.state_dict() if self.scheduler is not None else None}

    def load_state_dict(self, state: dict) -> None:
        self.optimizer.load_state_dict(state["optimizer"])
        if self.scheduler is not None and state["lr_scheduler"] is not None:
            self.scheduler.load_state_dict(state["lr_scheduler"])
