"""One tiny ROAR training run per test session, shared by the viz, review and detect tests.

The run is made on first use under the session's base temporary folder and reused after, so the
conftests of several test folders can each ask for it and only one training runs.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rawlogs import tiny_episodes_in


def single_thread_env() -> dict:
    return {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def trained_roar(tmp_path_factory) -> tuple[Path, Path]:
    """(run folder, episodes folder) of `roar_lab.train model=roar experiment=smoke`."""
    base = tmp_path_factory.getbasetemp() / "shared_trained_roar"
    run_dir, episodes = base / "run", base / "raw" / "episodes"
    if not (run_dir / "scores.json").exists():
        (base / "raw").mkdir(parents=True, exist_ok=True)
        tiny_episodes_in(base / "raw")
        result = subprocess.run(
            [sys.executable, "-m", "roar_lab.train", "model=roar", "experiment=smoke", "torch_threads=1",
             f"data.root={episodes}", f"hydra.run.dir={run_dir}"],
            capture_output=True, text=True, cwd=base, env=single_thread_env())
        assert result.returncode == 0, result.stderr[-3000:]
    return run_dir, episodes


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory):
    """(run folder, episodes folder) of the shared tiny ROAR run (import it into a conftest)."""
    return trained_roar(tmp_path_factory)
