"""Synthetic occlusion of the last k frames (paper Fig. 5): how do predictions evolve with k?

Modes, for the sensors chosen (camera, LiDAR or both):
    dark   a uniform dark image; every LiDAR range set to `lidar_range_m` (under the 0.3 m rule)
    blur   the frame's own image, heavily blurred and darkened; LiDAR as in "dark"
    real   the camera image and the LiDAR ranges of a real occluded frame given by the caller
The occluded sensors of the replaced frames get new automatic labels from the labeller's rules, so
models that read the labels at test time see what the labeller would have said.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from roar_lab.data.episode import Frame
from roar_lab.label.rules import OcclusionThresholds, label_frames

MODES = ("dark", "blur", "real")
SENSORS = ("camera", "lidar")


@dataclass(frozen=True)
class SyntheticOcclusion:
    mode: str = "dark"
    sensors: tuple[str, ...] = SENSORS
    dark_level: int = 20  # grey level of the uniform image (0..255)
    blur_sigma_px: float = 20.0
    blur_brightness: float = 0.5  # the blurred image is scaled by this
    lidar_range_m: float = 0.1  # paper's LiDAR rule: median under 0.3 m
    jpeg_quality: int = 90

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"occlusion mode must be one of {MODES}, got {self.mode!r}")
        if not self.sensors or set(self.sensors) - set(SENSORS):
            raise ValueError(f"occluded sensors must be a non-empty subset of {SENSORS}, "
                             f"got {self.sensors}")


def occlude_last(frames: Sequence[Frame], k: int, occlusion: SyntheticOcclusion = SyntheticOcclusion(),
                 source: Frame | None = None,
                 thresholds: OcclusionThresholds = OcclusionThresholds()) -> list[Frame]:
    """A copy of `frames` whose last `k` frames are occluded; `source` is needed in "real" mode."""
    if not 0 <= k <= len(frames):
        raise ValueError(f"k must be in 0..{len(frames)}, got {k}")
    if occlusion.mode == "real" and source is None:
        raise ValueError('mode "real" needs a source frame (a real occlusion)')
    kept = list(frames[:len(frames) - k])
    replaced = [_occluded(frame, occlusion, source) for frame in frames[len(frames) - k:]]
    return kept + _relabelled(replaced, occlusion.sensors, thresholds)


def _occluded(frame: Frame, occlusion: SyntheticOcclusion, source: Frame | None) -> Frame:
    changes = {}
    if "camera" in occlusion.sensors:
        changes["jpeg"] = source.jpeg if occlusion.mode == "real" else _image(frame.jpeg, occlusion)
    if "lidar" in occlusion.sensors:
        changes["lidar_ranges_m"] = (
            np.array(source.lidar_ranges_m, dtype=np.float32, copy=True) if occlusion.mode == "real"
            else np.full(len(frame.lidar_ranges_m), occlusion.lidar_range_m, dtype=np.float32))
    if frame.truth is not None:
        changes["truth"] = {**frame.truth, **{f"{sensor}_occluded": True for sensor in occlusion.sensors}}
    return dataclasses.replace(frame, **changes)


def _image(jpeg: bytes, occlusion: SyntheticOcclusion) -> bytes:
    original = cv2.imdecode(np.frombuffer(jpeg, dtype=np.uint8), cv2.IMREAD_COLOR)
    if original is None:
        raise ValueError("frame image does not decode")
    if occlusion.mode == "dark":
        image = np.full_like(original, occlusion.dark_level)
    else:
        blurred = cv2.GaussianBlur(original, (0, 0), occlusion.blur_sigma_px)
        image = cv2.convertScaleAbs(blurred, alpha=occlusion.blur_brightness)
    return cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, occlusion.jpeg_quality])[1].tobytes()


def _relabelled(frames: list[Frame], sensors: tuple[str, ...],
                thresholds: OcclusionThresholds) -> list[Frame]:
    """New automatic labels for the occluded sensors; the other sensor's label is kept."""
    if not frames:
        return []
    labels = label_frames([frame.jpeg for frame in frames],
                          np.stack([frame.lidar_ranges_m for frame in frames]), thresholds)
    relabelled = []
    for frame, new in zip(frames, labels):
        changes = {}
        if "camera" in sensors:
            changes.update(camera_occluded=new.camera_occluded, camera_source="auto",
                           image_sharpness=new.image_sharpness, image_variance=new.image_variance)
        if "lidar" in sensors:
            changes.update(lidar_occluded=new.lidar_occluded, lidar_source="auto",
                           lidar_centre_median_m=new.lidar_centre_median_m)
        relabelled.append(dataclasses.replace(
            frame, occlusion=dataclasses.replace(frame.occlusion, **changes)))
    return relabelled
