"""Failure labels of a run: y[t, k] = 1 exactly when t + k >= f, f the failure frame."""

from __future__ import annotations

import numpy as np


def failure_labels(run_length: int, failed: bool, horizon: int) -> np.ndarray:
    """(run_length, horizon) uint8 labels; all zeros for a run that ends without a failure.

    The failure frame is the run's last frame, whose labels are all ones.
    """
    if not failed:
        return np.zeros((run_length, horizon), dtype=np.uint8)
    t = np.arange(run_length)[:, None]
    k = np.arange(horizon)[None, :]
    return (t + k >= run_length - 1).astype(np.uint8)


def anomalous_count(run_lengths: list[int], failed: list[bool], horizon: int) -> int:
    """Samples with any positive label: the last ``horizon`` frames of each failed run."""
    return sum(min(n, horizon) for n, f in zip(run_lengths, failed) if f)
