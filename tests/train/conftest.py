import json

import pytest

from data_tools.convert.__main__ import main as convert_main
from rawlogs import BagPlan, write_bag


@pytest.fixture(scope="session")
def tiny_episodes(tmp_path_factory):
    """Eight small labelled episodes: three logs for training, one for testing, two failures each."""
    root = tmp_path_factory.mktemp("tiny")
    for index, split in enumerate(["train", "train", "train", "test"]):
        plan = BagPlan(duration_s=24, sensor_rate_hz=3, seed=index,
                       modes=[(0.0, 2), (10.0, 1), (11.0, 2), (20.0, 1)],
                       occluded_lidar_s=(4.0, 5.0))
        write_bag(root / f"log{index}.bag", plan)
        (root / f"log{index}.meta.json").write_text(json.dumps({"split": split}))
    episodes = root / "episodes"
    assert convert_main(["--format", "rosbag1", "--workers", "1", "--out", str(episodes),
                         str(root)]) == 0
    return episodes
