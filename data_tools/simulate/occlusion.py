"""Sensor occlusions: a leaf or mud on the camera lens, a leaf in front of the LiDAR, or both.

Occlusions start at random, independently of what lies ahead (so they happen in clear rows and
near obstacles alike), and mostly last 1-3 frames, sometimes longer. The paper gives no rates;
the ones below give about 5 % of frames with each sensor occluded and 1.5 % with both.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .lidar import BEAM_ANGLES, RANGE_MIN_M

START_RATE = {"camera": 0.012, "lidar": 0.012, "both": 0.006}  # per frame
SHORT_DURATIONS = (1, 2, 3)
SHORT_WEIGHTS = (0.5, 0.3, 0.2)
LONG_FRACTION = 0.15  # events lasting 4-12 frames
LONG_DURATIONS = (4, 12)
MUD_FRACTION = 0.35  # lens covers that are mud rather than a leaf
PARTIAL_LIDAR_FRACTION = 0.06  # leaves that cover only part of the scan's centre


@dataclass
class LensCover:
    """A leaf or mud on the lens: a soft-edged, blurred blob over most of the image."""

    mud: bool
    centre: tuple[float, float]  # pixels
    radius: float  # pixels
    lobes: np.ndarray  # radial shape of the outline
    colour: np.ndarray  # BGR
    opacity: float
    drift: tuple[float, float]  # pixels per frame (a leaf slides, mud stays)
    blotches: np.ndarray  # (6, 8) brightness pattern, blown up smoothly over the image

    def apply(self, image: np.ndarray, age: int) -> np.ndarray:
        mask = self._mask(age)
        blurred = cv2.blur(cv2.resize(image, (80, 60), interpolation=cv2.INTER_AREA), (9, 9))
        blurred = cv2.resize(blurred, (image.shape[1], image.shape[0]))
        tint = self._tint(image.shape)
        cover = blurred * (1.0 - self.opacity) + tint * self.opacity
        alpha = mask[..., None]
        return (image * (1.0 - alpha) + cover * alpha).astype(np.uint8)

    def _mask(self, age: int) -> np.ndarray:
        cx = self.centre[0] + self.drift[0] * age
        cy = self.centre[1] + self.drift[1] * age
        angle = np.linspace(0, 2 * np.pi, len(self.lobes), endpoint=False)
        r = self.radius * self.lobes
        pts = np.stack([cx + r * np.cos(angle), cy + r * np.sin(angle)], axis=1) / 4.0
        small = np.zeros((60, 80), np.float32)
        cv2.fillPoly(small, [np.round(pts).astype(np.int32)], 1.0)
        small = cv2.GaussianBlur(small, (0, 0), 2.5)
        return cv2.resize(small, (320, 240))

    def _tint(self, shape) -> np.ndarray:
        """Occluder colour: a soft gradient and blotches (light through a leaf, uneven mud)."""
        rows = np.linspace(1.15, 0.8, shape[0], dtype=np.float32)[:, None, None]
        small = cv2.GaussianBlur(cv2.resize(self.blotches, (80, 60), interpolation=cv2.INTER_CUBIC),
                                 (0, 0), 5)
        blotches = cv2.resize(small, (shape[1], shape[0]))[..., None]
        return self.colour[None, None, :] * rows * blotches


@dataclass
class LidarCover:
    """A leaf in front of the scanner: returns a few centimetres away over a wide arc."""

    centre: float  # bearing, rad
    half_span: float  # rad
    distance: float  # m
    holes: float  # fraction of beams that see past the leaf

    def apply(self, ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        covered = np.abs(BEAM_ANGLES - self.centre) < self.half_span
        covered &= rng.random(len(ranges)) >= self.holes
        bulge = 0.06 * np.cos((BEAM_ANGLES - self.centre) / self.half_span * np.pi / 2)
        leaf = self.distance + bulge + rng.normal(0.0, 0.01, len(ranges))
        out = ranges.copy()
        out[covered] = np.where(leaf[covered] < RANGE_MIN_M, 0.0, leaf[covered])
        return out.astype(np.float32)


@dataclass
class Occlusion:
    lens: LensCover | None
    lens_age: int
    lidar: LidarCover | None


class OcclusionEvents:
    """Markov process of occlusion events, advanced once per logged step."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.lens: LensCover | None = None
        self.lens_left = 0
        self.lens_age = 0
        self.lidar: LidarCover | None = None
        self.lidar_left = 0

    def step(self) -> Occlusion:
        self.lens_left -= 1
        self.lidar_left -= 1
        self.lens_age += 1
        if self.lens_left <= 0:
            self.lens = None
        if self.lidar_left <= 0:
            self.lidar = None
        u = self.rng.random(3)
        if u[0] < START_RATE["both"]:
            duration = self._duration()
            self._start_lens(duration, mud=False)
            self._start_lidar(duration)
        if u[1] < START_RATE["camera"] and self.lens is None:
            self._start_lens(self._duration(), mud=self.rng.random() < MUD_FRACTION)
        if u[2] < START_RATE["lidar"] and self.lidar is None:
            self._start_lidar(self._duration())
        return Occlusion(self.lens, self.lens_age, self.lidar)

    def _duration(self) -> int:
        if self.rng.random() < LONG_FRACTION:
            return int(self.rng.integers(LONG_DURATIONS[0], LONG_DURATIONS[1] + 1))
        return int(self.rng.choice(SHORT_DURATIONS, p=SHORT_WEIGHTS))

    def _start_lens(self, duration: int, mud: bool) -> None:
        rng = self.rng
        n = 24
        lobes = 1.0 + 0.18 * np.convolve(rng.normal(0, 1, n + 4), np.ones(5) / 5, "valid")
        if mud:
            colour = np.array([45, 65, 85]) * rng.uniform(0.6, 1.2)
            drift = (0.0, 0.0)
        else:
            colour = np.array([40, 120, 60]) * rng.uniform(0.5, 1.4)
            drift = tuple(rng.normal(0, 6, 2))
        self.lens = LensCover(
            mud=mud,
            centre=(rng.uniform(80, 240), rng.uniform(60, 180)),
            radius=rng.uniform(170, 300),
            lobes=lobes,
            colour=colour.astype(np.float32),
            opacity=rng.uniform(0.85, 1.0) if mud else rng.uniform(0.7, 0.95),
            drift=drift,
            blotches=rng.uniform(0.8, 1.2, (6, 8)).astype(np.float32),
        )
        self.lens_left, self.lens_age = duration, 0

    def _start_lidar(self, duration: int) -> None:
        rng = self.rng
        centre_span = np.radians(107.5)  # half of the centre 215 degrees the labeller looks at
        coverage = rng.uniform(0.35, 0.6) if rng.random() < PARTIAL_LIDAR_FRACTION \
            else rng.uniform(0.75, 1.25)
        self.lidar = LidarCover(
            centre=rng.normal(0.0, np.radians(12)),
            half_span=coverage * centre_span,
            distance=rng.uniform(0.03, 0.16),
            holes=rng.uniform(0.02, 0.12),
        )
        self.lidar_left = duration
