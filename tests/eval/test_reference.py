"""The reference learner's pieces: features, history, thresholds and false alarms."""

import logging

import cv2
import numpy as np
import pytest

from roar_lab.eval.metrics import threshold_at_recall
from roar_lab.data.windows import split_validation
from roar_lab.eval.reference import (FEATURE_NAMES, MISSING, EpisodeFeatures, ReferenceLearner,
                                     evaluate_reference, false_alarm_rate,
                                     false_alarm_ratio_interval, false_alarms_by_context,
                                     image_features, lidar_features, path_features, with_history)

START, END = -0.75 * np.pi, 0.75 * np.pi


def test_feature_names_match_the_features():
    scan = np.full(1081, 3.0, np.float32)
    image = cv2.imencode(".jpg", np.full((240, 320, 3), 100, np.uint8))[1].tobytes()
    row = lidar_features(scan, START, END) + path_features(np.zeros((9, 2))) + \
        image_features(image)
    assert len(row) == len(FEATURE_NAMES) and np.isfinite(row).all()


def test_a_leaf_on_the_lidar_hides_the_rows_but_leaves_numbers():
    scan = np.full(1081, 0.08, np.float32)
    row = dict(zip(FEATURE_NAMES, lidar_features(scan, START, END)))
    assert row["lidar_near_fraction"] == 1.0
    assert row["lane_offset"] == MISSING and row["lane_fit_share"] == 0.0


@pytest.mark.parametrize("offset_m, heading_rad", [(0.0, 0.0), (0.12, 0.1), (-0.15, -0.2)])
def test_the_lane_fit_finds_the_robots_place_between_the_rows(offset_m, heading_rad):
    """Stalks every 0.2 m on six row lines; the robot off-centre and turned."""
    rows_y = (np.arange(-3, 3) + 0.5) * 0.76
    along = np.arange(-3.0, 6.0, 0.2)
    world = np.array([(x, y) for y in rows_y for x in along])
    dx, dy = world[:, 0], world[:, 1] - offset_m
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    x, y = c * dx + s * dy, -s * dx + c * dy  # into the robot's frame
    angles = np.linspace(START, END, 1081)
    scan = np.full(1081, np.inf)
    for bearing, distance in sorted(zip(np.arctan2(y, x), np.hypot(x, y)), key=lambda p: -p[1]):
        beam = int(round((bearing - START) / (END - START) * 1080))
        if 0 <= beam < 1081 and abs(angles[beam] - bearing) < 0.01:
            scan[beam] = distance
    row = dict(zip(FEATURE_NAMES, lidar_features(scan, START, END)))
    assert row["lane_offset"] == pytest.approx(offset_m, abs=0.025)
    assert row["lane_heading"] == pytest.approx(heading_rad, abs=0.03)
    assert row["lane_fit_share"] > 0.5


def test_an_undecodable_image_is_an_error():
    with pytest.raises(ValueError, match="undecodable"):
        image_features(b"not a jpeg")


def test_history_appends_changes_and_has_none_before_the_start():
    features = np.arange(8, dtype=float).reshape(4, 2) ** 2
    out = with_history(features)
    assert out.shape == (4, 6)
    assert np.isnan(out[0, 2:]).all() and np.isnan(out[:3, 4:]).all()
    np.testing.assert_allclose(out[1:, 2:4], features[1:] - features[:-1])
    np.testing.assert_allclose(out[3, 4:], features[3] - features[0])


def test_threshold_gives_the_recall_asked_for():
    labels = np.array([[1, 0], [1, 1], [0, 1], [0, 0], [1, 0]])
    scores = np.array([[0.9, 0.1], [0.8, 0.7], [0.2, 0.6], [0.5, 0.4], [0.3, 0.05]])
    threshold = threshold_at_recall(labels, scores, 0.6)
    recall = (scores[labels == 1] >= threshold).mean()
    assert recall >= 0.6 and threshold == 0.7
    with pytest.raises(ValueError):
        threshold_at_recall(np.zeros((2, 2)), scores[:2], 0.6)


def test_false_alarms_count_harmless_total_occlusion_frames_only():
    labels = np.array([[0, 0], [0, 0], [0, 1], [1, 1], [0, 0]])
    scores = np.array([[0.9, 0.9], [0.1, 0.2], [0.8, 0.8], [0.9, 0.9], [0.95, 0.1]])
    total = np.array([True, True, True, False, False])
    rate, frames = false_alarm_rate(labels, scores, total, threshold=0.8)
    assert frames == 2 and rate == 0.5  # frames 0 and 1 are harmless; only frame 0 alarms
    rate, frames = false_alarm_rate(labels, scores, np.zeros(5, bool), threshold=0.8)
    assert frames == 0 and np.isnan(rate)


def test_false_alarms_by_context_split_the_same_count():
    labels = np.array([[0, 0], [0, 0], [0, 1], [1, 1], [0, 0], [0, 0]])
    scores = np.array([[0.9, 0.9], [0.1, 0.2], [0.8, 0.8], [0.9, 0.9], [0.95, 0.1], [0.1, 0.9]])
    total = np.array([True, True, True, False, False, True])
    context = np.array(["leaf", "contact", "leaf", "leaf", "leaf", "leaf"])
    counts = false_alarms_by_context(labels, scores, total, context, threshold=0.8)
    assert counts == {"contact": (1, 0), "leaf": (2, 2)}  # frames 2-4 are not harmless ones
    rate, frames = false_alarm_rate(labels, scores, total, threshold=0.8)
    assert frames == 3 and rate == 2 / 3


def _occluded_episode(history_alarms: int):
    """10 frames, horizon 2: frames 0-3 harmless total occlusion (the memoryless scores alarm
    on all four, the history scores on ``history_alarms``), the last two fail."""
    failure = np.zeros((10, 2), np.uint8)
    failure[8:] = 1
    occlusion = np.zeros((10, 2), bool)
    occlusion[:4] = True
    memoryless = np.where(failure, 0.5, 0.1)
    memoryless[:4] = 0.9
    history = np.where(failure, 0.5, 0.1)
    history[:history_alarms] = 0.9
    return EpisodeFeatures(np.zeros((10, 1)), failure, occlusion), memoryless, history


def _ratio_interval(*history_alarms: int, draws: int = 200):
    episodes, memoryless, history = zip(*(_occluded_episode(n) for n in history_alarms))
    return false_alarm_ratio_interval(list(episodes), np.concatenate(memoryless),
                                      np.concatenate(history), (0.5, 0.5), draws=draws)


def test_the_false_alarm_ratio_interval_resamples_whole_test_episodes():
    assert _ratio_interval(2, 2, 2) == (2.0, 2.0)  # the same ratio in every episode
    low, high = _ratio_interval(*[1, 3] * 4)  # ratio 2 over all, 4 or 4/3 episode by episode
    assert 4 / 3 < low < 2.0 < high < 4.0
    assert np.isnan(_ratio_interval(0, 0, draws=20)).all()  # no history alarm: no ratio


def _random_episodes(count: int, seed: int, horizon: int = 3) -> list[EpisodeFeatures]:
    """Episodes of 30 frames, every other one ending in a failure its features show coming."""
    rng = np.random.default_rng(seed)
    episodes = []
    for index in range(count):
        features = rng.normal(size=(30, 4))
        failure = np.zeros((30, horizon), np.uint8)
        if index % 2 == 0:
            failure[-horizon - 2:] = 1
            features[-horizon - 2:, 0] += 2.0
        occlusion = rng.random((30, 2)) < 0.5
        episodes.append(EpisodeFeatures(features, failure, occlusion))
    return episodes


def test_alarm_thresholds_come_from_validation_episodes_not_test_labels():
    train, test = _random_episodes(12, seed=0), _random_episodes(6, seed=1)
    results = evaluate_reference(train, test, recall=0.6, seed=0)
    relabelled = [EpisodeFeatures(e.features, 1 - e.failure, e.occlusion) for e in test]
    again = evaluate_reference(train, relabelled, recall=0.6, seed=0)
    fitted, validation = split_validation(train, 0.15, 0)
    for variant, result in results.items():
        assert again[variant].threshold == result.threshold
        np.testing.assert_array_equal(again[variant].scores, result.scores)
        learner = ReferenceLearner(variant=variant, seed=0).fit(fitted)
        val_labels = np.concatenate([e.failure for e in validation])
        assert result.threshold == threshold_at_recall(val_labels, learner.predict(validation),
                                                       0.6)
        assert result.validation_episodes == len(validation)


def test_a_validation_split_without_failures_is_an_error():
    train = [e for e in _random_episodes(12, seed=0) if not e.failure.any()]
    with pytest.raises(ValueError, match="validation episodes hold no failure"):
        evaluate_reference(train, _random_episodes(2, seed=1))


def test_a_step_without_positive_training_labels_predicts_zero(caplog):
    rng = np.random.default_rng(0)

    def episode(fails: bool) -> EpisodeFeatures:
        failure = np.zeros((30, 3), np.uint8)
        if fails:
            failure[-3:, 1:] = 1  # only the later steps ever see the failure coming
        return EpisodeFeatures(rng.normal(size=(30, len(FEATURE_NAMES))), failure,
                               np.zeros((30, 2), bool))

    episodes = [episode(i % 2 == 0) for i in range(8)]
    logger = logging.getLogger("roar_lab.eval.reference")  # whatever the package's propagation
    logger.addHandler(caplog.handler)
    try:
        learner = ReferenceLearner(variant="memoryless", max_iter=5).fit(episodes)
    finally:
        logger.removeHandler(caplog.handler)
    scores = learner.predict(episodes[:2])
    assert scores.shape == (60, 3) and np.all(scores[:, 0] == 0.0)
    assert np.all((scores[:, 1:] > 0) & (scores[:, 1:] < 1))
    assert "horizon step 0: every fitted label is 0" in caplog.text
