"""Streaming failure detection: the `Detector`, its scoring and alarm filter, and episode replay."""

from roar_lab.detect.detector import (Detector, DetectorConfig, DetectorResult, StalenessConfig)
from roar_lab.detect.errors import (DetectorInputError, InvalidDriveModeError, InvalidImageError,
                                    InvalidPathError, InvalidScanError, MissingInputError,
                                    StaleInputError)
from roar_lab.detect.scoring import AlarmConfig, AlarmFilter, alarm_series, discount_weights, discounted_score

__all__ = [
    "AlarmConfig", "AlarmFilter", "Detector", "DetectorConfig", "DetectorInputError", "DetectorResult",
    "InvalidDriveModeError", "InvalidImageError", "InvalidPathError", "InvalidScanError",
    "MissingInputError", "StaleInputError", "StalenessConfig", "alarm_series", "discount_weights",
    "discounted_score",
]
