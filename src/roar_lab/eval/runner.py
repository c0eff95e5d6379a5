"""The one episode runner: any model over whole episodes, in order, from a zero state.

Evaluation, the training loop's validation, the review and the experiments all run models through
`run_chunk` (one in-order piece of an episode, state carried in and out) or `run_episodes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from roar_lab.data.dataset import EpisodeChunkDataset, batch_inputs
from roar_lab.models.interface import StepInputs, StepModel, StepOutputs


def run_chunk(model: StepModel, batch: dict[str, torch.Tensor], state: torch.Tensor | None,
              reset_state: bool = False) -> StepOutputs:
    """Outputs (1, S, ...) of one in-order chunk; `next_state` is the state after its last frame.

    With `reset_state`, every frame starts from the zero state (the paper's reset-state mode).
    """
    inputs = batch_inputs(batch, state)
    if not reset_state:
        return model.forward_sequence(inputs)
    frames = StepInputs(**{name: value.transpose(0, 1) for name, value in vars(inputs).items()
                           if name != "state" and value is not None})
    return _frames_to_window(model.forward_sequence(frames))


def _frames_to_window(outputs: StepOutputs) -> StepOutputs:
    """(S, 1, ...) outputs of S independent one-frame windows -> (1, S, ...)."""
    values = outputs._init_values()
    for name, value in values.items():
        if isinstance(value, torch.Tensor) and name != "next_state":
            values[name] = value.transpose(0, 1)
    values["aux_losses"] = {key: value.transpose(0, 1) for key, value in values["aux_losses"].items()}
    values["next_state"] = None
    return StepOutputs(**values)


@dataclass
class EpisodeOutputs:
    """Per-frame outputs and labels of one episode."""

    failure_probs: np.ndarray  # (N, T)
    failure_labels: np.ndarray  # (N, T)
    occlusion_probs: np.ndarray | None  # (N, sensors)
    occlusion_labels: np.ndarray  # (N, 2)


@torch.no_grad()
def run_episodes(model: StepModel, dataset: EpisodeChunkDataset, device: str = "cpu",
                 reset_state: bool = False) -> list[EpisodeOutputs]:
    """Run `model` (in eval mode) over every episode of an evaluation dataset."""
    model.eval().to(device)
    per_episode: dict[int, list] = {}
    state = None
    for index in range(len(dataset)):
        sample = dataset[index]
        batch = {key: torch.from_numpy(value[None]).to(device) for key, value in sample.items()
                 if key not in ("episode", "first")}
        if sample["first"]:
            state = None
        outputs = run_chunk(model, batch, state, reset_state)
        state = outputs.next_state
        per_episode.setdefault(int(sample["episode"]), []).append((outputs, batch))
    return [_collect(chunks) for _, chunks in sorted(per_episode.items())]


def _collect(chunks: list[tuple[StepOutputs, dict]]) -> EpisodeOutputs:
    def cat(values):
        return np.concatenate([value[0].float().cpu().numpy() for value in values])
    occlusion = [outputs.occlusion_probs for outputs, _ in chunks]
    return EpisodeOutputs(
        failure_probs=cat([outputs.failure_probs for outputs, _ in chunks]),
        failure_labels=cat([batch["failure"] for _, batch in chunks]),
        occlusion_probs=None if occlusion[0] is None else cat(occlusion),
        occlusion_labels=cat([batch["occlusion_labels"] for _, batch in chunks]))
