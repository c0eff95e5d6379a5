"""``DataModule``: where a Trainer gets its data, one loader per split."""

from __future__ import annotations

from torch.utils.data import DataLoader


class DataModule:
    """Base class of data sources. A split a DataModule lacks returns None.

    ``setup(stage)`` runs first in every Trainer entry point, with stage "fit", "validate", "test"
    or "predict". The Trainer re-samples training loaders per (seed, epoch) and shards them under
    DDP, so a DataModule builds ordinary loaders (e.g. ``shuffle=True`` or a custom sampler).
    """

    def setup(self, stage: str) -> None: ...

    def train_dataloader(self) -> DataLoader | None:
        return None

    def val_dataloader(self) -> DataLoader | None:
        return None

    def test_dataloader(self) -> DataLoader | None:
        return None

    def predict_dataloader(self) -> DataLoader | None:
        return None
