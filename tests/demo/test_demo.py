"""The README's main job, end to end on the `tiny` preset with a minute-long training."""

import json
import os
import subprocess
import sys

import torch

from roar_lab.models.resnet import CameraTrunk


def test_demo_chain_on_the_tiny_preset(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run([sys.executable, "-m", "roar_lab.demo", "--out", str(tmp_path / "demo"),
                             "--preset", "tiny", "--pretrain-steps", "1", "--experiment", "smoke"],
                            capture_output=True, text=True, env=env, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    table = result.stdout.split("test split")[-1]
    assert "roar" in table and "paad" in table and "GBM" in table and "PR-AUC" in table
    demo = tmp_path / "demo"
    assert (demo / "runs" / "roar" / "scores.json").exists()
    assert len(list((demo / "episodes" / ".feature_cache").iterdir())) == 1  # one shared trunk
    assert "held-out R² heading" in result.stdout  # pretrain measures its trunk on test frames
    summary = json.loads((demo / "trunk.json").read_text())
    assert summary["steps"] == 1 and summary["heldout_r2"]["frames"] > 0
    assert {"heading_rad", "distance_ratio"} <= set(summary["heldout_r2"])
    trunk = CameraTrunk(str(demo / "trunk.pt"))
    assert trunk.downscale == 2 and summary["image_downscale"] == 2  # the demo's default
    assert trunk(torch.zeros(1, 3, 240, 320)).shape == (1, 64, 4, 5)
    rerun = subprocess.run([sys.executable, "-m", "roar_lab.demo", "--out", str(demo),
                            "--preset", "tiny", "--experiment", "smoke"],
                           capture_output=True, text=True, env=env, timeout=300)
    assert rerun.returncode == 0 and "train roar" not in rerun.stdout  # finished stages skipped


def test_a_failed_data_stage_is_one_error_line_and_exit_1(tmp_path):
    result = subprocess.run([sys.executable, "-m", "roar_lab.demo", "--out", str(tmp_path / "demo"),
                             "--preset", "no_such_preset"], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 1
    assert "error: stage simulate failed (exit" in result.stderr
    assert "Traceback" not in result.stderr.split("error: stage simulate")[-1]
