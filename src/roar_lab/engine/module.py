"""``Module``: a ``torch.nn.Module`` that knows how to train, evaluate and predict itself.

Subclasses implement ``training_step`` and ``configure_optimizers`` (and ``validation_step``,
``test_step``, ``predict_step`` as needed) and may override the epoch and batch hooks. The
Trainer calls the module's hook before the callbacks' hook of the same name, so callbacks see what
the module logged there.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import torch
from torch import nn

from . import distributed
from .batches import leading_dimension

if TYPE_CHECKING:
    from .trainer import Trainer


class Module(nn.Module):
    """Base class of trainable models.

    ``hparams`` (a plain dict) is saved into checkpoints. When one is loaded, the hparams named by
    ``checked_hparams`` (dotted keys or prefixes of them; None: all) must match; the rest is a
    record (paths, worker counts, batch sizes may change between a run and its resumption).
    ``sharded_evaluation = True`` makes validation, test and predict data sharded across ranks
    under DDP (the module then gathers what it needs with :meth:`all_gather`); by default every rank
    evaluates all of it.
    """

    sharded_evaluation: bool = False

    def __init__(self) -> None:
        super().__init__()
        self.hparams: dict = {}
        self.checked_hparams: tuple[str, ...] | None = None
        self._trainer: Trainer | None = None

    def __getstate__(self) -> dict:
        """Pickled and deep-copied modules leave their Trainer behind."""
        return {**super().__getstate__(), "_trainer": None}

    # Steps and optimisers.

    def training_step(self, batch: Any, batch_idx: int) -> torch.Tensor | dict:
        """The batch's loss (a scalar tensor), or a dict holding it under ``"loss"``."""
        raise NotImplementedError(f"{type(self).__name__} must implement training_step")

    def validation_step(self, batch: Any, batch_idx: int) -> Any:
        """Evaluate one validation batch (validation is skipped when this is not overridden)."""
        raise NotImplementedError(f"{type(self).__name__} does not implement validation_step")

    def test_step(self, batch: Any, batch_idx: int) -> Any:
        raise NotImplementedError(f"{type(self).__name__} does not implement test_step")

    def predict_step(self, batch: Any, batch_idx: int) -> Any:
        """One batch's predictions; by default ``self(batch)``."""
        return self(batch)

    def configure_optimizers(self) -> Any:
        """An optimizer, or ``{"optimizer": ..., "lr_scheduler": scheduler or {"scheduler": ...,
        "interval": "epoch" | "step", "monitor": metric name}}``."""
        raise NotImplementedError(f"{type(self).__name__} must implement configure_optimizers")

    def batch_size_of(self, batch: Any) -> int:
        """How many samples ``batch`` holds: weights logged means and counts throughput.

        Defaults to the first tensor's first dimension; override it where a sample is something
        else (e.g. every frame of a window of 8 frames).
        """
        return leading_dimension(batch)

    # Logging and the run.

    def log(self, name: str, value: float | torch.Tensor, on_step: bool = False,
            on_epoch: bool = True, prog_bar: bool = False, batch_size: int | None = None) -> None:
        """Report a scalar to callbacks, loggers and ``trainer.callback_metrics``.

        Epoch values are means weighted by ``batch_size`` (default: ``batch_size_of`` the current
        batch; 1 outside a batch). A step value is named ``name`` or, when also logged per epoch,
        ``name + "_step"``. Outside a Trainer this does nothing.
        """
        if self._trainer is not None:
            self._trainer._log_from_module(name, value, on_step, on_epoch, prog_bar, batch_size)

    def all_gather(self, data: torch.Tensor | list | dict) -> Any:
        """The tensors of every rank concatenated along dim 0, where ranks hold shards of the data.

        Training data is always sharded under DDP; evaluation data only with
        ``sharded_evaluation``. Where every rank sees all the data (and in a single process) this is
        the identity, so the same module code gives the same epoch metrics either way.
        """
        if self._trainer is not None and not self._trainer.data_is_sharded:
            return data
        return distributed.all_gather(data)

    @property
    def trainer(self) -> "Trainer":
        if self._trainer is None:
            raise RuntimeError(f"{type(self).__name__} is not attached to a Trainer")
        return self._trainer

    @property
    def current_epoch(self) -> int:
        return self._trainer.current_epoch if self._trainer is not None else 0

    @property
    def global_step(self) -> int:
        return self._trainer.global_step if self._trainer is not None else 0

    @property
    def device(self) -> torch.device:
        """Where the module's first parameter (or buffer) lives; CPU when it has none."""
        for tensor in (*self.parameters(), *self.buffers()):
            return tensor.device
        return torch.device("cpu")

    # Hooks: the Trainer calls each one before the callbacks' hook of the same name.

    def on_fit_start(self) -> None: ...

    def on_fit_end(self) -> None: ...

    def on_train_epoch_start(self) -> None: ...

    def on_train_batch_start(self, batch: Any, batch_idx: int) -> None: ...

    def on_train_batch_end(self, outputs: Any, batch: Any, batch_idx: int) -> None: ...

    def on_train_epoch_end(self) -> None: ...

    def on_validation_epoch_start(self) -> None: ...

    def on_validation_batch_end(self, outputs: Any, batch: Any, batch_idx: int) -> None: ...

    def on_validation_epoch_end(self) -> None: ...

    def on_validation_end(self) -> None: ...

    def on_test_epoch_start(self) -> None: ...

    def on_test_batch_end(self, outputs: Any, batch: Any, batch_idx: int) -> None: ...

    def on_test_epoch_end(self) -> None: ...

    def on_test_end(self) -> None: ...

    def on_predict_epoch_start(self) -> None: ...

    def on_predict_batch_end(self, outputs: Any, batch: Any, batch_idx: int) -> None: ...

    def on_predict_epoch_end(self) -> None: ...

    def on_predict_end(self) -> None: ...
