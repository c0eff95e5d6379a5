"""The failure score of one step and the alarm filter over successive scores (the PAAD ROS node).

Score: sum_k w_k p_k with w_k = alpha * gamma^k and alpha = (1 - gamma) / (1 - gamma^T), so the
weights sum to 1 and the score stays in [0, 1]. Alarm: raised when at least k of the last n scores
exceed a threshold; the filter forgets everything whenever the robot is not in autonomous mode.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

DISCOUNT = 0.95  # PAAD ROS node


def discount_weights(horizon: int, discount: float = DISCOUNT) -> np.ndarray:
    """w_k = alpha * discount^k for k = 0..T-1, alpha = (1 - discount) / (1 - discount^T)."""
    if horizon < 1:
        raise ValueError(f"horizon must be at least 1, got {horizon}")
    if not 0.0 < discount < 1.0:
        raise ValueError(f"discount must be in (0, 1), got {discount}")
    alpha = (1.0 - discount) / (1.0 - discount ** horizon)
    return alpha * discount ** np.arange(horizon, dtype=np.float64)


def discounted_score(failure_probs: np.ndarray, discount: float = DISCOUNT) -> np.ndarray:
    """Score of each row of (..., T) probabilities (T read from the last axis)."""
    probs = np.asarray(failure_probs, dtype=np.float64)
    return probs @ discount_weights(probs.shape[-1], discount)


@dataclass(frozen=True)
class AlarmConfig:
    """Alarm when at least `min_above` of the last `window` scores exceed `threshold`."""

    threshold: float = 0.5  # PAAD ROS node
    min_above: int = 3  # PAAD ROS node: 3 of the last 3
    window: int = 3

    def __post_init__(self):
        if not 0.0 <= self.threshold <= 1.0:
            raise ValueError(f"threshold must be a probability in [0, 1], got {self.threshold}")
        if not 1 <= self.min_above <= self.window:
            raise ValueError(f"need 1 <= min_above <= window, got {self.min_above} of {self.window}")


class AlarmFilter:
    """k-of-n filter over successive scores; `update` returns the alarm state after a score."""

    def __init__(self, config: AlarmConfig = AlarmConfig()):
        self.config = config
        self._above: deque[bool] = deque(maxlen=config.window)

    def update(self, score: float, autonomous: bool = True) -> bool:
        """Add one score; outside autonomous mode the filter resets and the alarm is off."""
        if not autonomous:
            self.reset()
            return False
        self._above.append(bool(score > self.config.threshold))
        return sum(self._above) >= self.config.min_above

    def reset(self) -> None:
        self._above.clear()

    @property
    def alarm(self) -> bool:
        return sum(self._above) >= self.config.min_above


def alarm_series(scores: np.ndarray, autonomous: np.ndarray | None = None,
                 config: AlarmConfig = AlarmConfig()) -> np.ndarray:
    """Alarm state after each score of a sequence (for offline evaluation and review)."""
    alarm_filter = AlarmFilter(config)
    modes = np.ones(len(scores), dtype=bool) if autonomous is None else np.asarray(autonomous)
    return np.array([alarm_filter.update(float(s), bool(m)) for s, m in zip(scores, modes)],
                    dtype=bool)
