import numpy as np
import pytest

from roar_lab.detect.scoring import (AlarmConfig, AlarmFilter, alarm_series, discount_weights,
                                     discounted_score)


def test_weights_follow_facts_and_sum_to_one():
    weights = discount_weights(10)
    alpha = (1 - 0.95) / (1 - 0.95 ** 10)
    np.testing.assert_allclose(weights, alpha * 0.95 ** np.arange(10))
    assert weights.sum() == pytest.approx(1.0)
    assert discount_weights(4, 0.5).sum() == pytest.approx(1.0)


def test_score_reads_the_horizon_from_the_probabilities():
    probs = np.array([[1.0] * 6, [0.0] * 6, [1, 0, 0, 0, 0, 0]])
    scores = discounted_score(probs)
    np.testing.assert_allclose(scores, [1.0, 0.0, discount_weights(6)[0]])
    assert discounted_score(np.full(10, 0.3)) == pytest.approx(0.3)


@pytest.mark.parametrize("horizon, discount", [(0, 0.95), (10, 1.0), (10, 0.0)])
def test_bad_weights_are_refused(horizon, discount):
    with pytest.raises(ValueError):
        discount_weights(horizon, discount)


def test_alarm_needs_three_of_the_last_three_strictly_above():
    alarm = AlarmFilter()
    assert [alarm.update(s) for s in (0.6, 0.6, 0.6, 0.4, 0.6, 0.6, 0.5, 0.6)] == [
        False, False, True, False, False, False, False, False]


def test_alarm_resets_outside_autonomous_mode():
    alarm = AlarmFilter()
    assert not alarm.update(0.9) and not alarm.update(0.9)
    assert not alarm.update(0.9, autonomous=False)
    assert [alarm.update(0.9) for _ in range(3)] == [False, False, True]
    assert alarm.alarm
    alarm.reset()
    assert not alarm.alarm


def test_k_of_n_is_configurable():
    scores = np.array([0.9, 0.1, 0.9, 0.1, 0.1, 0.1])
    config = AlarmConfig(threshold=0.8, min_above=2, window=3)
    np.testing.assert_array_equal(alarm_series(scores, config=config),
                                  [False, False, True, False, False, False])
    modes = np.array([True, True, False, True, True, True])
    assert not alarm_series(scores, modes, config).any()
    with pytest.raises(ValueError):
        AlarmConfig(min_above=4, window=3)
