"""``ProgressBar``: a tqdm bar per training epoch and evaluation run, with loss and throughput."""

from __future__ import annotations

import time
from typing import IO

from tqdm import tqdm

from .base import Callback


class ProgressBar(Callback):
    """Show batches done, the training loss, samples/s and the metrics logged with ``prog_bar``.

    Throughput counts ``trainer.batch_sample_count`` per batch: the ``batch_size`` the module
    passed to ``log`` in that step, else ``module.batch_size_of(batch)``. Only rank 0 draws.
    """

    def __init__(self, file: IO[str] | None = None) -> None:
        self.file = file
        self._train_bar: tqdm | None = None
        self._eval_bar: tqdm | None = None
        self._samples = 0
        self._started = 0.0

    def on_train_epoch_start(self, trainer, module) -> None:
        self._train_bar = self._open(trainer, f"epoch {trainer.current_epoch}",
                                     trainer.num_train_batches, leave=True)
        self._samples, self._started = 0, time.perf_counter()

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        self._samples += trainer.batch_sample_count
        elapsed = max(time.perf_counter() - self._started, 1e-9)
        postfix = {"loss": f"{float(outputs['loss']):.4g}",
                   "samples/s": f"{self._samples / elapsed:.1f}"}
        postfix.update({name: f"{value:.4g}" for name, value in trainer.progress_bar_metrics.items()})
        self._train_bar.set_postfix(postfix, refresh=False)
        self._train_bar.update(1)

    def on_train_epoch_end(self, trainer, module) -> None:
        self._close()

    def on_validation_epoch_start(self, trainer, module) -> None:
        self._open_eval(trainer, "validate")

    def on_validation_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        self._eval_bar.update(1)

    def on_validation_epoch_end(self, trainer, module) -> None:
        self._close_eval()

    def on_test_epoch_start(self, trainer, module) -> None:
        self._open_eval(trainer, "test")

    def on_test_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        self._eval_bar.update(1)

    def on_test_epoch_end(self, trainer, module) -> None:
        self._close_eval()

    def on_predict_epoch_start(self, trainer, module) -> None:
        self._open_eval(trainer, "predict")

    def on_predict_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        self._eval_bar.update(1)

    def on_predict_epoch_end(self, trainer, module) -> None:
        self._close_eval()

    def on_exception(self, trainer, module, error) -> None:
        self._close_eval()
        self._close()

    def _open(self, trainer, description: str, total: int | None, leave: bool) -> tqdm:
        return tqdm(total=total, desc=description, leave=leave, file=self.file, unit="batch",
                    dynamic_ncols=True, disable=not trainer.is_global_zero)

    def _open_eval(self, trainer, description: str) -> None:
        self._eval_bar = self._open(trainer, description, trainer.num_eval_batches, leave=False)

    def _close_eval(self) -> None:
        if self._eval_bar is not None:
            self._eval_bar.close()
            self._eval_bar = None

    def _close(self) -> None:
        if self._train_bar is not None:
            self._train_bar.close()
            self._train_bar = None
