"""Which frames make a training sample: episode index, windows, anomaly and rebalancing.

A training sample is a window of `length` contiguous frames of one episode (the paper uses 8,
non-overlapping: stride = length), plus one ending on the episode's last frame where the stride
does not reach it; an episode shorter than `length` gives one window of all its frames (padded
after its last frame when read, `roar_lab.data.dataset.pad_window`). So no episode's failure is
left out. A window is *anomalous* when any of its frames has a positive failure label (the robot
fails within T steps of some frame in the window), *normal* otherwise.

Rebalancing, redrawn every epoch from (seed, epoch): every anomalous window is used twice, as
recorded and flipped left-right (the reference's failure flip augmentation); normal windows are
under-sampled to `normal_per_anomalous` times the number of anomalous samples (the reference keeps
every k-th normal sample with k = round(normal / (2 failures)) - 1, i.e. about one normal per
flipped-or-not anomalous sample: normal_per_anomalous = 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from roar_lab.data.episode import EpisodeReader


@dataclass
class EpisodeInfo:
    """What the sampler and the splits need of an episode, without its images."""

    path: Path
    split: str
    failure: np.ndarray  # (N, T)
    occlusion: np.ndarray  # (N, 2) [camera, lidar]

    @property
    def frames(self) -> int:
        return len(self.failure)


def read_episode_info(path: Path) -> EpisodeInfo:
    with EpisodeReader(path) as reader:
        arrays = reader.arrays()
        return EpisodeInfo(path=Path(path), split=reader.metadata.split,
                           failure=arrays.failure,
                           occlusion=np.stack([arrays.camera_occluded, arrays.lidar_occluded],
                                              axis=1).astype(np.float32))


def split_validation(train: list[EpisodeInfo], fraction: float, seed: int
                     ) -> tuple[list[EpisodeInfo], list[EpisodeInfo]]:
    """Hold out about `fraction` of the training frames as whole episodes (never by frame).

    Episodes that end in a failure and those that do not are held out in the same proportion, so
    the validation split has failures to select checkpoints and thresholds on; of each kind at
    least one episode stays for training where there are two or more.
    """
    rng = np.random.default_rng(seed)
    held_out: list[int] = []
    for ends_in_failure in (True, False):
        group = [i for i, info in enumerate(train) if bool(info.failure[-1].any()) == ends_in_failure]
        order = rng.permutation(group)
        total = sum(train[i].frames for i in group)
        taken = 0
        for index in order[: max(len(group) - 1, 1)]:
            if taken >= fraction * total:
                break
            held_out.append(int(index))
            taken += train[index].frames
    kept = [info for i, info in enumerate(train) if i not in set(held_out)]
    return kept, [train[i] for i in sorted(held_out)]


@dataclass(frozen=True)
class Window:
    episode: int
    start: int
    length: int
    anomalous: bool


def make_windows(episodes: list[EpisodeInfo], length: int, stride: int) -> list[Window]:
    """Windows of `length` frames every `stride` frames, and one that ends on the episode's last
    frame (the failure, in an episode that ends in one) where the stride does not reach it; an
    episode shorter than `length` gives one window of all its frames."""
    windows = []
    for episode_index, info in enumerate(episodes):
        for start, span in _window_spans(info.frames, length, stride):
            anomalous = bool(info.failure[start:start + span].any())
            windows.append(Window(episode_index, start, span, anomalous))
    return windows


def _window_spans(frames: int, length: int, stride: int) -> list[tuple[int, int]]:
    """(start, length) of an episode's windows."""
    if frames < length:
        return [(0, frames)] if frames else []
    starts = list(range(0, frames - length + 1, stride))
    if starts[-1] != frames - length:
        starts.append(frames - length)
    return [(start, length) for start in starts]


class RebalancedSampler(torch.utils.data.Sampler[int]):
    """Sample ids for one epoch, redrawn from (seed, epoch).

    A sample id is `epoch * 2 * len(windows) + 2 * window + flipped`: it carries the epoch to the
    dataset (for its seeded augmentation) without any state shared with the worker processes.
    Call `set_epoch` before each epoch (the trainer does) so a resumed run sees the same samples.
    """

    def __init__(self, windows: list[Window], normal_per_anomalous: float, flip_anomalous: bool,
                 seed: int):
        self.anomalous = np.array([i for i, w in enumerate(windows) if w.anomalous], dtype=np.int64)
        self.normal = np.array([i for i, w in enumerate(windows) if not w.anomalous], dtype=np.int64)
        self.normal_per_anomalous = normal_per_anomalous
        self.flip_anomalous = flip_anomalous
        self.seed = seed
        self.epoch = 0
        self.samples_per_epoch = 2 * len(windows)
        self._cached: tuple[int, np.ndarray] | None = None

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def _epoch_indices(self) -> np.ndarray:
        if self._cached is None or self._cached[0] != self.epoch:
            self._cached = (self.epoch, self._draw())
        return self._cached[1]

    def _draw(self) -> np.ndarray:
        rng = np.random.default_rng((self.seed, self.epoch))
        anomalous = [2 * self.anomalous]
        if self.flip_anomalous:
            anomalous.append(2 * self.anomalous + 1)
        anomalous_samples = np.concatenate(anomalous)
        if len(anomalous_samples) == 0:
            normal_count = len(self.normal)
        else:
            normal_count = min(len(self.normal),
                               int(round(self.normal_per_anomalous * len(anomalous_samples))))
        normal_samples = 2 * rng.choice(self.normal, size=normal_count, replace=False)
        order = rng.permutation(np.concatenate([anomalous_samples, normal_samples]))
        return order + self.epoch * self.samples_per_epoch

    def __iter__(self):
        return iter(self._epoch_indices().tolist())

    def __len__(self) -> int:
        return len(self._epoch_indices())
