import pytest

from rawlogs import tiny_episodes_in


@pytest.fixture(scope="session")
def tiny_episodes(tmp_path_factory):
    """Eight small labelled episodes: three logs for training, one for testing, two failures each."""
    return tiny_episodes_in(tmp_path_factory.mktemp("tiny"))
