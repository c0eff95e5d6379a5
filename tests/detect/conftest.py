"""Fixtures: the counting model and one valid message of each detector input."""

import pytest

from detect.counting_model import CountingModel
from viz.tiny_episodes import field_jpeg, scan, straight_path
from viz.trained_run import trained_run  # noqa: F401  (a fixture)


@pytest.fixture
def counting_model():
    return CountingModel()


@pytest.fixture
def messages():
    """JPEG bytes, LiDAR ranges and planned poses, all valid."""
    return field_jpeg(0), scan(), straight_path()

