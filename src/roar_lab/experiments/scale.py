"""Experiment scales (`conf/scale/*.yaml`): how much data, how many seeds, which training preset."""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import OmegaConf

from roar_lab.configs import config_files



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
    return sorted(entry.name.removesuffix(".yaml") for entry in config_files().joinpath("scale").iterdir()
                  if entry.name.endswith(".yaml"))


def load_scale(name: str) -> Scale:
    path = config_files().joinpath("scale", f"{name}.yaml")
    if not path.is_file():
        raise ValueError(f"--scale {name}: no {path}; known scales: {', '.join(scale_names())}")
    values = OmegaConf.to_container(OmegaConf.create(path.read_text()), resolve=True)
    try:
        return Scale(name=name, simulator_preset=values["simulator"]["preset"],
                     simulator_seed=int(values["simulator"]["seed"]),
                     pretrain_steps=int(values["pretrain_steps"]), seeds=int(values["seeds"]),
                     jobs=int(values["jobs"]), train_overrides=tuple(values["train_overrides"]),
                     inference=InferenceSettings(**values.get("inference", {})),
                     synthetic=SyntheticSettings(**values.get("synthetic", {})))
    except (KeyError, TypeError) as error:
        raise ValueError(f"{path}: missing or unknown setting ({error})") from error
