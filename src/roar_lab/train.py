"""python -m roar_lab.train [model=roar] [ablation=none] [data.root=episodes/] [seed=0] ...

Trains one model on a folder of episodes and scores it on the test split. Each run writes into its
Hydra run folder: `.hydra/` (the resolved config), `checkpoints/` (best.ckpt by val/pr_auc,
last.ckpt), `metrics.jsonl` / `metrics.csv`, and `scores.json` (final validation and test scores).
`-m` sweeps, e.g. `python -m roar_lab.train -m model=roar,paad seed=1,2,3,4,5`.
"""

from __future__ import annotations

import os
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from roar_lab.atomic import write_json_atomic
from roar_lab.build import datamodule_from_config, model_from_config, task_from_config
from roar_lab.configs import CONFIG_PATH
from roar_lab.data.episode_data import EpisodeDataModule
from roar_lab.engine import EarlyStopping, ModelCheckpoint, Trainer, seed_everything
from roar_lab.viz.callback import diagnostics_from_config

SCORE_KEYS = ("pr_auc", "f1", "best_threshold", "f1_at_val_threshold")


def make_trainer(cfg: DictConfig, run_dir: Path, data: EpisodeDataModule) -> Trainer:
    settings = cfg.trainer
    callbacks = [ModelCheckpoint(dirpath=run_dir / "checkpoints", monitor="val/pr_auc", mode="max")]
    if settings.early_stopping_patience:
        callbacks.append(EarlyStopping(monitor="val/pr_auc", mode="max",
                                       patience=settings.early_stopping_patience))
    callbacks += diagnostics_from_config(cfg, data)
    return Trainer(max_epochs=settings.max_epochs, max_steps=settings.max_steps,
                   accelerator=settings.accelerator, precision=str(settings.precision),
                   gradient_clip_val=settings.gradient_clip_val, callbacks=callbacks,
                   default_root_dir=run_dir, seed=cfg.seed,
                   log_every_n_steps=settings.log_every_n_steps,
                   check_val_every_n_epoch=settings.check_val_every_n_epoch,
                   limit_train_batches=settings.limit_train_batches or 1.0,
                   limit_val_batches=settings.limit_val_batches or 1.0,
                   enable_progress_bar=settings.enable_progress_bar)


def train(cfg: DictConfig, run_dir: Path) -> dict[str, float]:
    """Fit, then score the best checkpoint: validation (threshold) and test."""
    if cfg.get("torch_threads"):
        torch.set_num_threads(cfg.torch_threads)
    seed_everything(cfg.seed)
    model = model_from_config(cfg)
    task = task_from_config(cfg, model)
    data = datamodule_from_config(cfg, model)
    trainer = make_trainer(cfg, run_dir, data)
    trainer.fit(task, data, ckpt_path="last" if cfg.trainer.resume else None)
    best = "best" if (run_dir / "checkpoints" / "best.ckpt").exists() else "last"
    scores = {key: value for key, value in trainer.validate(task, data, ckpt_path=best).items()
              if key.startswith("val/")}
    if cfg.evaluate.test and data.splits["test"]:
        scores.update({key: value for key, value in trainer.test(task, data).items()
                       if key.startswith("test/")})
    scores["checkpoint"] = str(run_dir / "checkpoints" / f"{best}.ckpt")
    if trainer.is_global_zero:
        write_json_atomic(run_dir / "scores.json", scores)
    return scores


def print_scores(scores: dict) -> None:
    for split in ("val", "test"):
        for key in SCORE_KEYS:
            if f"{split}/{key}" in scores:
                print(f"{split}/{key}: {scores[f'{split}/{key}']:.4f}")
    if "test/pr_auc" in scores:
        print(f"pr_auc: {scores['test/pr_auc']:.4f}")
        print(f"f1: {scores['test/f1']:.4f}")


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="train")
def main(cfg: DictConfig) -> float:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    scores = train(cfg, run_dir)
    if int(os.environ.get("RANK", 0)) == 0:
        print(f"run folder: {run_dir}")
        print_scores(scores)
    return float(scores.get("test/pr_auc", scores.get("val/pr_auc", float("nan"))))


if __name__ == "__main__":
    main()
