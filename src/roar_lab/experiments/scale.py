"""Experiment scales (`conf/scale/*.yaml`): how much data, how many seeds, which training preset."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import OmegaConf

SCALE_DIR = Path(__file__).resolve().parents[3] / "conf" / "scale"


@dataclass(frozen=True)
class InferenceSettings:
    warmup: int = 10
    steps: int = 50


@dataclass(frozen=True)
class SyntheticSettings:
    max_occluded: int = 6
    clip_length: int = 8
    clips: int = 40
    mode: str = "dark"
    obstacle_within_m: float | None = 2.0


@dataclass(frozen=True)
class Scale:
    name: str
    simulator_preset: str
    simulator_seed: int
    pretrain_steps: int
    seeds: int
    jobs: int
    train_overrides: tuple[str, ...]
    inference: InferenceSettings = field(default_factory=InferenceSettings)
    synthetic: SyntheticSettings = field(default_factory=SyntheticSettings)


def scale_names() -> list[str]:
    return sorted(path.stem for path in SCALE_DIR.glob("*.yaml"))


def load_scale(name: str) -> Scale:
    path = SCALE_DIR / f"{name}.yaml"
    if not path.exists():
        raise ValueError(f"--scale {name}: no {path}; known scales: {', '.join(scale_names())}")
    values = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    try:
        return Scale(name=name, simulator_preset=values["simulator"]["preset"],
                     simulator_seed=int(values["simulator"]["seed"]),
                     pretrain_steps=int(values["pretrain_steps"]), seeds=int(values["seeds"]),
                     jobs=int(values["jobs"]), train_overrides=tuple(values["train_overrides"]),
                     inference=InferenceSettings(**values.get("inference", {})),
                     synthetic=SyntheticSettings(**values.get("synthetic", {})))
    except (KeyError, TypeError) as error:
        raise ValueError(f"{path}: missing or unknown setting ({error})") from error
