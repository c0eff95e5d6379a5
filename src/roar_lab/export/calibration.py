"""Calibration frames for int8: the model's inputs as the Detector gives them on real driving.

Each run (an episode, or any sequence of messages) starts from the zero state and carries it
from frame to frame, so the activation ranges are those the deployed step sees.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from roar_lab.data.episode import EpisodeReader
from roar_lab.detect.detector import Detector, DetectorConfig
from roar_lab.detect.errors import DetectorInputError
from roar_lab.models.interface import StepInputs, StepModel

# One frame's messages: JPEG bytes, LiDAR ranges (m), planned poses (robot frame), time (s).
Message = tuple[bytes, np.ndarray, np.ndarray, float]


def episode_runs(episodes: list[Path], max_frames: int) -> Iterator[list[Message]]:
    """The first frames of each episode, the same number from each, `max_frames` in all."""
    per_episode = max(1, -(-max_frames // max(len(episodes), 1)))
    for path in episodes:
        with EpisodeReader(path) as reader:
            run = []
            for index, frame in enumerate(reader.frames()):
                if index >= per_episode:
                    break
                run.append((frame.jpeg, frame.lidar_ranges_m, frame.path_xy,
                            frame.timestamp_ns * 1e-9))
        yield run


def calibration_inputs(model: StepModel, config: DetectorConfig, runs: Iterable[Iterable[Message]],
                       max_frames: int) -> Iterator[StepInputs]:
    """The model's inputs at each frame of the runs (state from the frames before), up to
    `max_frames` in all; a frame the detector refuses is skipped."""
    detector, given = Detector(model, config), 0
    for run in runs:
        detector.reset()
        for jpeg, ranges, path, stamp_s in run:
            if given >= max_frames:
                return
            detector.update_drive_mode(config.autonomous_mode)
            try:
                detector.update_image(jpeg, stamp_s)
                detector.update_scan(ranges, stamp_s)
                detector.update_path(path, stamp_s)
                inputs = detector.model_inputs()
                detector.tick(stamp_s)
            except DetectorInputError:
                continue
            given += 1
            yield inputs
