"""``Callback``: hooks the Trainer calls at fixed points of a run, before the module's own hook."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..module import Module
    from ..trainer import Trainer


class Callback:
    """Base class of callbacks; every hook does nothing by default.

    A callback with resumable state returns it from ``state_dict`` (tensors and plain Python values
    only); checkpoints store it under ``state_key`` and resuming hands it to ``load_state_dict``.

    Each hook runs before the module's hook of the same name (Lightning's order), with one
    exception: a ``monitoring`` callback (one that acts on the epoch's final metrics:
    checkpointing, early stopping, the metrics files) runs its ``on_train_epoch_end`` after the
    module's and after the epoch's scheduler step. The epoch's validation or test metrics are
    final in ``on_validation_end`` / ``on_test_end``.
    """

    monitoring: bool = False

    @property
    def state_key(self) -> str:
        return type(self).__qualname__

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None: ...

    def on_fit_start(self, trainer: Trainer, module: Module) -> None: ...

    def on_fit_end(self, trainer: Trainer, module: Module) -> None: ...

    def on_exception(self, trainer: Trainer, module: Module, error: BaseException) -> None: ...

    def on_train_epoch_start(self, trainer: Trainer, module: Module) -> None: ...

    def on_train_batch_start(self, trainer: Trainer, module: Module, batch: Any,
                             batch_idx: int) -> None: ...

    def on_train_batch_end(self, trainer: Trainer, module: Module, outputs: Any, batch: Any,
                           batch_idx: int) -> None: ...

    def on_train_epoch_end(self, trainer: Trainer, module: Module) -> None: ...

    def on_validation_epoch_start(self, trainer: Trainer, module: Module) -> None: ...

    def on_validation_batch_end(self, trainer: Trainer, module: Module, outputs: Any, batch: Any,
                                batch_idx: int) -> None: ...

    def on_validation_epoch_end(self, trainer: Trainer, module: Module) -> None: ...

    def on_validation_end(self, trainer: Trainer, module: Module) -> None: ...

    def on_test_epoch_start(self, trainer: Trainer, module: Module) -> None: ...

    def on_test_batch_end(self, trainer: Trainer, module: Module, outputs: Any, batch: Any,
                          batch_idx: int) -> None: ...

    def on_test_epoch_end(self, trainer: Trainer, module: Module) -> None: ...

    def on_test_end(self, trainer: Trainer, module: Module) -> None: ...

    def on_predict_epoch_start(self, trainer: Trainer, module: Module) -> None: ...

    def on_predict_batch_end(self, trainer: Trainer, module: Module, outputs: Any, batch: Any,
                             batch_idx: int) -> None: ...

    def on_predict_epoch_end(self, trainer: Trainer, module: Module) -> None: ...

    def on_predict_end(self, trainer: Trainer, module: Module) -> None: ...
