"""One tiny ROAR training run per test session, shared by the viz, review and detect tests.

The run is made on first use under the session's base temporary folder and reused after, so the
conftests of several test folders can each ask for it and only one training runs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from data_tools.convert.__main__ import main as convert_main
from rawlogs import BagPlan, write_bag


def single_thread_env() -> dict:
    return {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def rawlog_episodes(root: Path) -> Path:
    """The train tests' tiny episodes: four 24 s logs at 3 Hz, two episodes each."""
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


def trained_roar(tmp_path_factory) -> tuple[Path, Path]:
    """(run folder, episodes folder) of `roar_lab.train model=roar trainer=smoke`."""
    base = tmp_path_factory.getbasetemp() / "shared_trained_roar"
    run_dir, episodes = base / "run", base / "raw" / "episodes"
    if not (run_dir / "scores.json").exists():
        (base / "raw").mkdir(parents=True, exist_ok=True)
        rawlog_episodes(base / "raw")
        result = subprocess.run(
            [sys.executable, "-m", "roar_lab.train", "model=roar", "trainer=smoke", "torch_threads=1",
             f"data.root={episodes}", f"hydra.run.dir={run_dir}"],
            capture_output=True, text=True, cwd=base, env=single_thread_env())
        assert result.returncode == 0, result.stderr[-3000:]
    return run_dir, episodes


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory):
    """(run folder, episodes folder) of the shared tiny ROAR run (import it into a conftest)."""
    return trained_roar(tmp_path_factory)
