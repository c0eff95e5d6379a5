"""Typed errors of the detector's inputs: every one is a `DetectorInputError` (a ValueError)."""

from __future__ import annotations


class DetectorInputError(ValueError):
    """An input the detector cannot use; the detector is unchanged and stays usable."""


class InvalidImageError(DetectorInputError):
    """A camera image that does not decode or has the wrong shape or type."""


class InvalidScanError(DetectorInputError):
    """LiDAR ranges of the wrong length, all NaN, or negative."""


class InvalidPathError(DetectorInputError):
    """Planned poses of the wrong shape, empty, or not finite."""


class InvalidDriveModeError(DetectorInputError):
    """A drive mode that is not an integer."""


class StaleInputError(DetectorInputError):
    """Inputs whose latest value is older than its staleness bound.

    inputs: the stale input names; ages_s: their ages in seconds (inf when never received).
    """

    def __init__(self, inputs: tuple[str, ...], ages_s: dict[str, float], bounds_s: dict[str, float]):
        self.inputs = inputs
        self.ages_s = ages_s
        details = ", ".join(f"{name} {_age(ages_s[name])} (bound {bounds_s[name]:g} s)"
                            for name in inputs)
        super().__init__(f"stale inputs: {details}")


class MissingInputError(StaleInputError):
    """Inputs never received since the detector started (nothing to fall back on)."""


def _age(age_s: float) -> str:
    return "never received" if age_s == float("inf") else f"{age_s:.3f} s old"
