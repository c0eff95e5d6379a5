"""Reference learner: gradient-boosted trees on hand-made per-frame sensor features.

A yardstick for the networks and for the simulator: scikit-learn's
``HistGradientBoostingClassifier``, one per horizon step, on features computed from an episode's
own sensor data (LiDAR ranges, planned path, a decoded camera image; never the ground truth).
Two variants:

- ``memoryless``: the current frame's features only;
- ``history``: the same plus their changes over the last 1 and 3 frames (NaN where the episode
  has no such frame), which is how a detector with a memory can tell a brief harmless occlusion
  from the last frames of a drift into the row.

``false_alarm_rate`` asks what the paper's thesis asks: at the threshold that gives a detector a
chosen recall, how many frames with both sensors occluded but no failure ahead raise an alarm.
``evaluate_reference`` sets that threshold on validation episodes held out of the training split
(``split_validation``, as the networks' runs do) and applies it to the test split, so no test
label chooses it; ``false_alarm_ratio_interval`` says how far the memoryless / history ratio of
those rates could move on another test split of the same world (a bootstrap over the test
episodes, the thresholds kept); ``false_alarms_by_context`` counts the alarms per situation the
caller names (what covers the sensors, how far the next failure is).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .bootstrap import RunScores, bootstrap, draw_resamples, interval
from .metrics import average_precision, threshold_at_recall

log = logging.getLogger(__name__)

VARIANTS = ("memoryless", "history")
HISTORY_LAGS = (1, 3)  # changes over the last 1 and 3 frames
LIDAR_FAR_M = 10.0  # no return counts as this far
LEAF_RANGE_M = 0.3  # paper: LiDAR occlusion threshold; closer returns are leaves on the sensor
SECTOR_EDGES_DEG = np.linspace(-67.5, 67.5, 10)  # nine 15-degree sectors ahead
IMAGE_GRID = (4, 4)  # rows x columns of the image's block means
CORRIDOR_HALF_WIDTH_M = 0.26  # the robot's half width and 10 cm
CORRIDOR_CLEAR_M = 5.0  # nothing solid ahead in the corridor
CLUSTER_POINTS, CLUSTER_DEPTH_M, CLUSTER_WIDTH_M = 8, 0.1, 0.06
ROW_SPACING_M = 0.76  # corn rows 30 in apart (the field's layout, known to the robot)
LANE_HEADINGS_RAD = np.radians(np.arange(-24.0, 24.1, 1.5))
LANE_BIN_M, LANE_MIN_POINTS = 0.02, 20
# A quantity the frame does not show (a row line hidden by a leaf): a number, not NaN, so that
# its change over the last frames still tells the trees what it was before.
MISSING = 0.0
VAL_FRACTION = 0.15  # of the training frames held out by episode for thresholds (data.val_fraction)


@dataclass
class EpisodeFeatures:
    """Per-frame features, labels and occlusion labels of one episode."""

    features: np.ndarray  # (frames, FEATURE_NAMES)
    failure: np.ndarray  # (frames, horizon)
    occlusion: np.ndarray  # (frames, 2) [camera, lidar] occlusion labels

    @property
    def total_occlusion(self) -> np.ndarray:
        """(frames,) both occlusion labels set."""
        return self.occlusion.all(axis=1)

    @property
    def frames(self) -> int:
        """Frame count (with ``failure``, what ``split_validation`` reads of an episode)."""
        return len(self.failure)


def lidar_features(ranges_m: np.ndarray, start_angle_rad: float, end_angle_rad: float) -> list:
    """Near-return fraction, centre median, sector minima, the corridor ahead, the lane fit."""
    ranges = np.asarray(ranges_m, dtype=np.float64)
    angles = np.linspace(start_angle_rad, end_angle_rad, len(ranges))
    centre = np.abs(angles) <= np.radians(107.5)  # paper: the centre 215 degrees
    valid = np.isfinite(ranges) & (ranges > 0)
    near = ~valid & (ranges == 0) | valid & (ranges < LEAF_RANGE_M)
    far = valid & (ranges >= LEAF_RANGE_M)
    clipped = np.where(valid, ranges, LIDAR_FAR_M)
    out = [near[centre].mean(), float(np.median(clipped[centre]))]
    degrees = np.degrees(angles)
    for low, high in zip(SECTOR_EDGES_DEG[:-1], SECTOR_EDGES_DEG[1:]):
        sector = far & (degrees >= low) & (degrees < high)
        out.append(float(ranges[sector].min()) if sector.any() else LIDAR_FAR_M)
    x, y = clipped * np.cos(angles), clipped * np.sin(angles)
    corridor = valid & (np.abs(y) < CORRIDOR_HALF_WIDTH_M) & (x > 0.05) & (x < 4.0)
    ahead = _first_solid(x[corridor], y[corridor])
    front = corridor & (x >= ahead) & (x < ahead + CLUSTER_DEPTH_M)
    out += [ahead, float(np.sum(corridor & (x < 2.5))),
            float(np.ptp(y[front])) if front.any() else 0.0]
    return out + _lane_fit(x[far], y[far])


def _first_solid(along_m: np.ndarray, lateral_m: np.ndarray) -> float:
    """Distance to the first solid thing ahead: a slice of CLUSTER_DEPTH_M along the corridor
    with CLUSTER_POINTS returns spread over CLUSTER_WIDTH_M or more (a leaf in the scan plane is
    narrower). CORRIDOR_CLEAR_M when there is none."""
    cells = np.floor(along_m / CLUSTER_DEPTH_M).astype(int)
    for cell in np.unique(cells):
        inside = cells == cell
        if inside.sum() >= CLUSTER_POINTS and np.ptp(lateral_m[inside]) >= CLUSTER_WIDTH_M:
            return float(along_m[inside].min())
    return CORRIDOR_CLEAR_M


def _lane_fit(x_m: np.ndarray, y_m: np.ndarray) -> list:
    """The robot's place in the lane from the stalks: offset from the lane centre (left
    positive), heading relative to the rows, and the share of returns on the fitted row lines.

    For each candidate heading the returns are turned into the rows' frame and folded onto one
    row spacing; the rows (this lane's and those beyond) pile up in one bin where the heading is
    right. Leaves and leaning stalks in the lane spread out instead.
    """
    keep = (np.abs(x_m) < 3.0) & (np.abs(y_m) < 2.0)
    if keep.sum() < LANE_MIN_POINTS:
        return [MISSING, MISSING, 0.0]
    x, y = x_m[keep], y_m[keep]
    lateral = x[None, :] * np.sin(LANE_HEADINGS_RAD)[:, None] \
        + y[None, :] * np.cos(LANE_HEADINGS_RAD)[:, None]
    bins = round(ROW_SPACING_M / LANE_BIN_M)
    phase = np.floor(np.mod(lateral, ROW_SPACING_M) / LANE_BIN_M).astype(int) % bins
    counts = np.bincount((phase + bins * np.arange(len(LANE_HEADINGS_RAD))[:, None]).ravel(),
                         minlength=bins * len(LANE_HEADINGS_RAD)).reshape(-1, bins)
    smooth = counts + np.roll(counts, 1, axis=1) + np.roll(counts, -1, axis=1)
    heading, peak = np.unravel_index(np.argmax(smooth), smooth.shape)
    offset = ROW_SPACING_M / 2 - (peak + 0.5) * LANE_BIN_M
    offset = (offset + ROW_SPACING_M / 2) % ROW_SPACING_M - ROW_SPACING_M / 2
    share = smooth[heading, peak] / x.size
    return [float(offset), float(LANE_HEADINGS_RAD[heading]), float(share)]


def path_features(path_xy: np.ndarray) -> list:
    """Reach, lateral offsets along the plan and its largest lateral excursion."""
    path = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)[:9]
    if len(path) == 0 or not np.isfinite(path).all():
        return [MISSING] * 6
    picks = [path[min(i, len(path) - 1), 1] for i in (2, 5, 8)]
    return [float(np.abs(path[-1, 0])), *picks, float(np.abs(path[:, 1]).max()),
            float(path[-1, 1] - path[0, 1])]


def image_features(jpeg: bytes) -> list:
    """Brightness, contrast, sharpness, block means of brightness and greenness, ground colour."""
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_REDUCED_COLOR_4)
    if image is None:
        raise ValueError("undecodable camera image")
    image = image.astype(np.float32)
    grey = image.mean(axis=2)
    green = image[..., 1] - 0.5 * (image[..., 0] + image[..., 2])
    h, w = grey.shape
    ground = image[h * 3 // 4:, w // 4: w * 3 // 4].reshape(-1, 3).mean(axis=0)
    return [float(grey.mean()), float(grey.std()), float(cv2.Laplacian(grey, cv2.CV_32F).var()),
            *_block_means(grey), *_block_means(green), *ground]


def _block_means(channel: np.ndarray) -> np.ndarray:
    rows, cols = IMAGE_GRID
    h, w = channel.shape
    return channel[: h - h % rows, : w - w % cols].reshape(
        rows, h // rows, cols, w // cols).mean(axis=(1, 3)).ravel()


FEATURE_NAMES = (
    ["lidar_near_fraction", "lidar_centre_median"]
    + [f"lidar_sector{i}_min" for i in range(len(SECTOR_EDGES_DEG) - 1)]
    + ["corridor_ahead", "corridor_points", "corridor_width"]
    + ["lane_offset", "lane_heading", "lane_fit_share"]
    + ["path_reach", "path_y3", "path_y6", "path_y9", "path_max_abs_y", "path_shift"]
    + ["image_mean", "image_std", "image_sharpness"]
    + [f"image_grey_{i}" for i in range(IMAGE_GRID[0] * IMAGE_GRID[1])]
    + [f"image_green_{i}" for i in range(IMAGE_GRID[0] * IMAGE_GRID[1])]
    + ["ground_b", "ground_g", "ground_r"]
)


def episode_features(path: str | Path) -> EpisodeFeatures:
    """Features of every frame of one episode file (one pass, images decoded at 1/4 size)."""
    from roar_lab.data.episode import EpisodeReader

    rows, failure, occlusion = [], [], []
    with EpisodeReader(path) as reader:
        for index, frame in enumerate(reader.frames(with_images=True)):
            try:
                row = lidar_features(frame.lidar_ranges_m, frame.lidar_start_angle_rad,
                                     frame.lidar_end_angle_rad)
                row += path_features(frame.path_xy) + image_features(frame.jpeg)
            except ValueError as error:
                raise ValueError(f"{path}: frame {index}: {error}") from error
            rows.append(row)
            failure.append(frame.failure)
            occlusion.append((frame.occlusion.camera_occluded, frame.occlusion.lidar_occluded))
    if not rows:
        raise ValueError(f"{path}: episode has no frames")
    return EpisodeFeatures(np.array(rows, dtype=np.float64), np.stack(failure).astype(np.uint8),
                           np.array(occlusion, dtype=bool))


def with_history(features: np.ndarray, lags=HISTORY_LAGS) -> np.ndarray:
    """Append the change of every feature over each lag (NaN before the episode's start)."""
    parts = [features]
    for lag in lags:
        change = np.full_like(features, np.nan)
        change[lag:] = features[lag:] - features[:-lag]
        parts.append(change)
    return np.concatenate(parts, axis=1)


def design_matrix(episodes: list[EpisodeFeatures], variant: str) -> np.ndarray:
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; choose from {', '.join(VARIANTS)}")
    per_episode = [e.features if variant == "memoryless" else with_history(e.features)
                   for e in episodes]
    return np.concatenate(per_episode)


@dataclass(frozen=True)
class _Constant:
    """A horizon step whose training labels are all one value."""

    probability: float

    def predict_proba(self, inputs: np.ndarray) -> np.ndarray:
        return np.tile([1.0 - self.probability, self.probability], (len(inputs), 1))


@dataclass
class ReferenceLearner:
    """One gradient-boosted classifier per horizon step.

    Early stopping watches whole held-out training episodes (``validation_fraction`` of them,
    drawn with ``seed``), as the networks' validation split does: frames drawn at random from
    the same episodes as the fitted ones would score a memorised episode as a good fit.
    """

    variant: str = "history"
    max_iter: int = 300
    learning_rate: float = 0.08
    max_leaf_nodes: int = 31
    validation_fraction: float = 0.15
    seed: int = 0
    models: list = field(default_factory=list)

    def fit(self, episodes: list[EpisodeFeatures]) -> "ReferenceLearner":
        from sklearn.ensemble import HistGradientBoostingClassifier

        fitted, held_out = self._split(episodes)
        inputs, held_out_inputs = (design_matrix(part, self.variant) for part in (fitted, held_out))
        labels = np.concatenate([e.failure for e in fitted])
        held_out_labels = np.concatenate([e.failure for e in held_out])
        self.models = []
        for step in range(labels.shape[1]):
            model = HistGradientBoostingClassifier(
                max_iter=self.max_iter, learning_rate=self.learning_rate,
                max_leaf_nodes=self.max_leaf_nodes, early_stopping=True, n_iter_no_change=20,
                random_state=self.seed)
            column = labels[:, step]
            if column.min() == column.max():  # nothing to learn: the label itself
                log.warning(f"reference learner: horizon step {step}: every fitted label is "
                            f"{column[0]} (too few failures in the training episodes); it "
                            f"predicts {column[0]}")
                self.models.append(_Constant(float(column[0])))
                continue
            self.models.append(model.fit(inputs, column, X_val=held_out_inputs,
                                         y_val=held_out_labels[:, step]))
        return self

    def _split(self, episodes: list[EpisodeFeatures]):
        """(fitted, held out) episodes; at least one of each."""
        if len(episodes) < 2:
            raise ValueError("the reference learner needs at least 2 training episodes "
                             "(one is held out for early stopping)")
        order = np.random.default_rng(self.seed).permutation(len(episodes))
        held = min(max(round(self.validation_fraction * len(episodes)), 1), len(episodes) - 1)
        return [episodes[i] for i in order[held:]], [episodes[i] for i in order[:held]]

    def predict(self, episodes: list[EpisodeFeatures]) -> np.ndarray:
        """(frames, horizon) failure probabilities, episodes concatenated in order."""
        inputs = design_matrix(episodes, self.variant)
        return np.stack([model.predict_proba(inputs)[:, 1] for model in self.models], axis=1)


def false_alarm_rate(labels: np.ndarray, scores: np.ndarray, total_occlusion: np.ndarray,
                     threshold: float) -> tuple[float, int]:
    """(rate, frames): harmless total-occlusion frames whose score reaches ``threshold``.

    A frame is harmless when none of its horizon labels is set; it raises an alarm when any of
    its step scores is at or above the threshold.
    """
    harmless, alarm = _harmless_alarms(labels, scores, total_occlusion, threshold)
    if not harmless.any():
        return float("nan"), 0
    return float(alarm[harmless].mean()), int(harmless.sum())


def false_alarms_by_context(labels: np.ndarray, scores: np.ndarray, total_occlusion: np.ndarray,
                            context: np.ndarray, threshold: float) -> dict[str, tuple[int, int]]:
    """{context: (harmless total-occlusion frames, alarms among them)}, as in
    ``false_alarm_rate``; ``context`` names each frame's situation (what covers the sensors,
    how far the failure is), so that the alarms can be traced to where they come from."""
    harmless, alarm = _harmless_alarms(labels, scores, total_occlusion, threshold)
    context, alarm = np.asarray(context)[harmless], alarm[harmless]
    names, frames = np.unique(context, return_counts=True)
    return {str(name): (int(count), int(alarm[context == name].sum()))
            for name, count in zip(names, frames)}


def _harmless_alarms(labels, scores, total_occlusion, threshold):
    """(frames,) masks: harmless total occlusion, and any step score at the threshold."""
    harmless = np.asarray(total_occlusion, dtype=bool) & ~np.asarray(labels, dtype=bool).any(axis=1)
    return harmless, (np.asarray(scores) >= threshold).any(axis=1)


@dataclass
class ReferenceResult:
    variant: str
    pr_auc: float  # test
    threshold: float  # gives ``recall`` on the validation episodes
    test_recall: float  # what that threshold gives on the test split
    false_alarm_rate: float  # test, at ``threshold``
    harmless_total_occlusion_frames: int
    validation_episodes: int
    scores: np.ndarray  # test


def evaluate_reference(train: list[EpisodeFeatures], test: list[EpisodeFeatures],
                       recall: float = 0.6, seed: int = 0,
                       val_fraction: float = VAL_FRACTION) -> dict[str, ReferenceResult]:
    """Fit both variants on ``train`` less the validation episodes that ``split_validation``
    holds out (``val_fraction``, ``seed``), set each one's threshold at ``recall`` on those
    validation episodes and score it on ``test`` at that threshold."""
    from roar_lab.data.windows import split_validation

    fitted, validation = split_validation(train, val_fraction, seed)
    val_labels = np.concatenate([e.failure for e in validation])
    if not val_labels.any():
        raise ValueError("the validation episodes hold no failure: no threshold gives a recall")
    labels = np.concatenate([e.failure for e in test])
    total = np.concatenate([e.total_occlusion for e in test])
    results = {}
    for variant in VARIANTS:
        learner = ReferenceLearner(variant=variant, seed=seed).fit(fitted)
        threshold = threshold_at_recall(val_labels, learner.predict(validation), recall)
        scores = learner.predict(test)
        rate, frames = false_alarm_rate(labels, scores, total, threshold)
        results[variant] = ReferenceResult(
            variant, average_precision(labels, scores), threshold,
            _recall(labels, scores, threshold), rate, frames, len(validation), scores)
    return results


def _recall(labels: np.ndarray, scores: np.ndarray, threshold: float) -> float:
    """The share of positive (frame, step) pairs scored at or above ``threshold``."""
    positive = np.asarray(labels, dtype=bool)
    return float(np.mean(np.asarray(scores)[positive] >= threshold)) if positive.any() \
        else float("nan")


def false_alarm_ratio_interval(test: list[EpisodeFeatures], memoryless_scores: np.ndarray,
                               history_scores: np.ndarray, thresholds: tuple[float, float],
                               draws: int = 1000, seed: int = 0) -> tuple[float, float]:
    """95 % interval of the memoryless / history false-alarm ratio over resampled test episodes.

    Each draw takes the test episodes with replacement (both learners' scores on the same
    draw) and divides the two rates at the learners' fixed ``thresholds`` (memoryless, history;
    set on validation episodes, ``evaluate_reference``); draws without a harmless total
    occlusion or in which the history learner raises no alarm (an infinite ratio) are left out.
    """
    horizon = test[0].failure.shape[1]
    labels = np.concatenate([np.c_[e.failure, e.total_occlusion] for e in test])
    scores = np.concatenate([memoryless_scores, history_scores], axis=1)
    episode = np.concatenate([np.full(len(e.failure), i) for i, e in enumerate(test)])

    def ratio(drawn_labels: np.ndarray, drawn_scores: np.ndarray) -> float:
        failure, total = drawn_labels[:, :horizon], drawn_labels[:, horizon].astype(bool)
        memoryless = false_alarm_rate(failure, drawn_scores[:, :horizon], total, thresholds[0])[0]
        history = false_alarm_rate(failure, drawn_scores[:, horizon:], total, thresholds[1])[0]
        return memoryless / history if history > 0 else float("nan")

    resamples = draw_resamples(len(test), 1, draws, seed)
    return interval(bootstrap([RunScores(labels, scores, episode)], [ratio], resamples))
