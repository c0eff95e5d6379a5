"""python -m roar_lab.pretrain --episodes DIR --out trunk.pt [--steps 60] ...

Pretrains the camera trunk on the visual-navigation task (PAAD reference): regress the robot's heading
relative to the row and its distance ratio (lateral position) from one image, with the reference's
VisionNavNet (ResNet-18 trunk, 3x3 conv 512->64, fc 1280->64, dropout 0.5, fc 64->2). The labels are
the simulator's ground truth (`/truth` channel of training episodes). The output is a
`{'state_dict': ...}` file that every model loads as `camera_trunk=trunk.pt`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from roar_lab.argtypes import non_negative_int, positive_float, positive_int
from roar_lab.data.episode import EpisodeReader, list_episodes
from roar_lab.data.preprocess import PreprocessConfig, decode_rgb, normalise_image
from roar_lab.engine import Module, Trainer, seed_everything
from roar_lab.engine.checkpoint import write_atomic, serialize
from roar_lab.engine.datamodule import DataModule
from roar_lab.models.visnav import VisNavNet

TARGETS = ("heading_rad", "distance_ratio")


class TruthFrames(torch.utils.data.Dataset):
    """(image, [heading, distance ratio]) of every training frame with ground truth."""

    def __init__(self, paths: list[Path], config: PreprocessConfig):
        self.paths, self.config = paths, config
        self.index: list[tuple[int, int, np.ndarray]] = []
        for episode, path in enumerate(paths):
            with EpisodeReader(path) as reader:
                truth = reader.arrays().truth
            if truth is None:
                continue
            targets = np.stack([truth[name].astype(np.float32) for name in TARGETS], axis=1)
            self.index.extend((episode, frame, target) for frame, target in enumerate(targets))
        self._readers: dict[int, EpisodeReader] = {}
        targets = np.array([target for _, _, target in self.index]).reshape(-1, len(TARGETS))
        # Standardised targets: heading (~0.05 rad) and ratio (~0.5) vary on different scales.
        self.target_mean = targets.mean(axis=0) if len(targets) else np.zeros(len(TARGETS))
        self.target_std = targets.std(axis=0) + 1e-6 if len(targets) else np.ones(len(TARGETS))

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, item: int):
        episode, frame, target = self.index[item]
        if episode not in self._readers:
            self._readers[episode] = EpisodeReader(self.paths[episode])
        jpeg = self._readers[episode].frame(frame).jpeg
        standardised = ((target - self.target_mean) / self.target_std).astype(np.float32)
        return (torch.from_numpy(normalise_image(decode_rgb(jpeg, self.config))),
                torch.from_numpy(standardised))

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_readers": {}}


class VisNavTask(Module):
    def __init__(self, lr: float):
        super().__init__()
        self.net = VisNavNet()
        self.lr = lr
        self.hparams = {"task": "visnav", "lr": lr}

    def training_step(self, batch, batch_idx):
        images, targets = batch
        loss = torch.nn.functional.mse_loss(self.net(images), targets)
        self.log("train/loss", loss.detach(), on_step=True, prog_bar=True)
        return loss

    def configure_optimizers(self):
        return torch.optim.Adam(self.net.parameters(), lr=self.lr)


class TruthData(DataModule):
    def __init__(self, dataset: TruthFrames, batch_size: int, workers: int):
        self.dataset, self.batch_size, self.workers = dataset, batch_size, workers

    def train_dataloader(self):
        return torch.utils.data.DataLoader(self.dataset, batch_size=self.batch_size, shuffle=True,
                                           num_workers=self.workers, drop_last=True)


def pretrain(episodes: Path, out: Path, steps: int, batch_size: int, lr: float, seed: int,
             workers: int = 0) -> float:
    """Train for `steps` optimiser steps; writes the trunk file, returns the mean training loss
    (mean squared error of the standardised targets: 1.0 is what predicting the mean scores).

    With `steps=0` it writes the seeded initial weights: a fixed random trunk that several models
    can share (and so share one feature cache).
    """
    seed_everything(seed)
    task = VisNavTask(lr)
    if steps == 0:
        write_atomic(serialize({"state_dict": task.net.state_dict()}), out)
        return float("nan")
    paths = [p for p in list_episodes(episodes) if EpisodeReader(p).metadata.split == "train"]
    dataset = TruthFrames(paths, PreprocessConfig())
    if len(dataset) < batch_size:
        raise ValueError(f"{episodes}: {len(dataset)} training frames with ground truth; the "
                         f"visual-navigation labels come from the simulator's /truth channel")
    trainer = Trainer(max_epochs=None, max_steps=steps, default_root_dir=out.parent / f".{out.stem}_run",
                      seed=seed, log_every_n_steps=10, enable_progress_bar=True)
    trainer.fit(task, TruthData(dataset, batch_size, workers))
    write_atomic(serialize({"state_dict": task.net.state_dict()}), out)
    return float(trainer.callback_metrics.get("train/loss", float("nan")))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m roar_lab.pretrain", description=__doc__)
    parser.add_argument("--episodes", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True, help="trunk weights file to write")
    parser.add_argument("--steps", type=non_negative_int, default=60)
    parser.add_argument("--batch-size", type=positive_int, default=16)
    parser.add_argument("--lr", type=positive_float, default=0.0005)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=non_negative_int, default=0)
    args = parser.parse_args(argv)
    loss = pretrain(args.episodes, args.out, args.steps, args.batch_size, args.lr, args.seed,
                    args.workers)
    print(f"visual-navigation training loss (standardised MSE, 1 = predicting the mean) over "
          f"{args.steps} steps: {loss:.3f}; trunk written to {args.out}")


if __name__ == "__main__":
    main()
