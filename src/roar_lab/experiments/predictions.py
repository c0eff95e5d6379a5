"""A finished run's per-frame predictions on a split, computed once and kept in the run folder.

`RUN/predictions_SPLIT[_reset_state].npz` holds the evaluation runner's outputs (the best
checkpoint over whole episodes, in order, from a zero state) with each frame's episode and index,
so curves and occlusion statistics need no second pass; it is rebuilt when the checkpoint is newer.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roar_lab.atomic import atomic_output
from roar_lab.build import datamodule_from_config
from roar_lab.eval.runner import run_episodes
from roar_lab.trained import load_task, resolve_checkpoint


@dataclass
class SplitPredictions:
    failure_probs: np.ndarray  # (N, T)
    failure_labels: np.ndarray  # (N, T)
    occlusion_labels: np.ndarray  # (N, 2) [camera, lidar]
    episode: np.ndarray  # (N,) index into `episode_paths`
    frame: np.ndarray  # (N,) frame index within its episode
    episode_paths: list[str]

    @property
    def frame_scores(self) -> np.ndarray:
        """A frame's alarm score: its highest probability over the horizon (a frame is flagged
        when any of its (frame, step) pairs is predicted positive)."""
        return self.failure_probs.max(axis=1)


def cache_path(run: Path, split: str, reset_state: bool) -> Path:
    return run / f"predictions_{split}{'_reset_state' if reset_state else ''}.npz"


def run_predictions(run: Path, split: str = "test", reset_state: bool = False) -> SplitPredictions:
    """Predictions of the run's best checkpoint on `split` (cached in the run folder). A run
    without checkpoints (the reference learner's) has only its stored predictions."""
    path = cache_path(run, split, reset_state)
    has_checkpoint = (run / "checkpoints").is_dir()
    checkpoint = resolve_checkpoint(run) if has_checkpoint else None
    if path.exists() and (checkpoint is None or path.stat().st_mtime >= checkpoint.stat().st_mtime):
        with np.load(path) as stored:
            return SplitPredictions(**{key: stored[key] for key in stored.files if key != "episode_paths"},
                                    episode_paths=[str(p) for p in stored["episode_paths"]])
    if checkpoint is None:
        raise FileNotFoundError(f"{run}: no checkpoints/ and no {path.name}")
    predictions = compute_predictions(checkpoint, split, reset_state)
    save_predictions(predictions, path)
    return predictions


def save_predictions(predictions: SplitPredictions, path: Path) -> None:
    with atomic_output(path) as file:
        np.savez(file, **{**vars(predictions), "episode_paths": np.array(predictions.episode_paths)})


def compute_predictions(checkpoint: Path, split: str, reset_state: bool) -> SplitPredictions:
    task, cfg, _ = load_task(checkpoint)
    data = datamodule_from_config(cfg, task.model)
    data.setup("test")
    dataset = data.evaluation_dataset(split)
    if dataset is None:
        raise ValueError(f"{cfg.data.root}: no {split} episodes to predict on")
    outputs = run_episodes(task.model, dataset, reset_state=reset_state)
    return SplitPredictions(
        failure_probs=np.concatenate([o.failure_probs for o in outputs]),
        failure_labels=np.concatenate([o.failure_labels for o in outputs]),
        occlusion_labels=np.concatenate([o.occlusion_labels for o in outputs]),
        episode=np.concatenate([np.full(len(o.failure_probs), i) for i, o in enumerate(outputs)]),
        frame=np.concatenate([np.arange(len(o.failure_probs)) for o in outputs]),
        episode_paths=[str(info.path) for info in data.splits[split]])
