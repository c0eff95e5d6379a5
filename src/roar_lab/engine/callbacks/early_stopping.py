"""``EarlyStopping``: stop training when a monitored epoch metric stops improving."""

from __future__ import annotations

from .base import Callback
from .monitor import check_mode, improves


class EarlyStopping(Callback):
    """Stop after ``patience`` epochs in which ``monitor`` did not improve by more than ``min_delta``.

    Epochs in which ``monitor`` was not logged (e.g. without validation) do not count.
    """

    monitoring = True

    def __init__(self, monitor: str, patience: int = 3, mode: str = "min",
                 min_delta: float = 0.0) -> None:
        self.monitor = monitor
        self.patience = patience
        self.mode = check_mode(mode)
        self.min_delta = min_delta
        self.best_score: float | None = None
        self.wait_count = 0
        self.stopped_epoch: int | None = None

    @property
    def state_key(self) -> str:
        return f"EarlyStopping{{monitor={self.monitor!r}, mode={self.mode!r}}}"

    def state_dict(self) -> dict:
        return {"best_score": self.best_score, "wait_count": self.wait_count,
                "stopped_epoch": self.stopped_epoch}

    def load_state_dict(self, state: dict) -> None:
        self.best_score = state["best_score"]
        self.wait_count = state["wait_count"]
        self.stopped_epoch = state["stopped_epoch"]

    def on_train_epoch_end(self, trainer, module) -> None:
        if self.monitor not in trainer.epoch_metrics:
            return
        value = trainer.epoch_metrics[self.monitor]
        if improves(value, self.best_score, self.mode, self.min_delta):
            self.best_score, self.wait_count = value, 0
            return
        self.wait_count += 1
        if self.wait_count >= self.patience:
            self.stopped_epoch = trainer.current_epoch
            trainer.should_stop = True
