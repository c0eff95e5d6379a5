"""The one model interface: ``StepInputs`` -> ``StepModel.step`` -> ``StepOutputs``.

Every model splits a step into ``encode`` (per-frame features, no state, batched over any number of
frames) and ``fuse`` (features + previous state -> outputs). ``forward_sequence`` encodes a whole
(B, S, ...) window in one batch, then fuses step by step carrying the state, which equals a loop of
``step`` calls. Callers read what a model needs from its properties, never from its name.
"""

from dataclasses import dataclass, field, fields
from typing import Callable

import torch
from torch import Tensor, nn

OCCLUSION_SENSORS = ("camera", "lidar")  # column order of occlusion labels
STEP_DIMS = {"camera": 4, "path_image": 4, "lidar": 2, "planned_path": 3, "occlusion_labels": 2}


def _map_tensors(values: dict, fn: Callable[[Tensor], Tensor]) -> dict:
    """Apply fn to every tensor in values, also inside dicts; leave other values as they are."""
    def apply(value):
        if isinstance(value, Tensor):
            return fn(value)
        if isinstance(value, dict):
            return {key: apply(item) for key, item in value.items()}
        return value
    return {key: apply(value) for key, value in values.items()}


@dataclass
class StepInputs:
    """Inputs of one step, (B, ...), or of a window, (B, S, ...) (``state`` stays (B, D) then).

    camera: ImageNet-normalised RGB (B,3,240,320), or the frozen trunk's output (B,64,4,5)
        (``model.encode_camera``); the model tells them apart by shape.
    path_image: planned path drawn white on black, (B,1,240,320) in [0,1], or its ROI crop (B,1,128,320).
    lidar: ranges clipped to [0, 1.85] m and divided by 1.85, (B,1081).
    planned_path: planned poses (B,P,2), x forward and y lateral in metres, P >= horizon.
    occlusion_labels: automatic labels (B,2), columns [camera, lidar], 1 = occluded.
    state: the previous step's ``next_state`` (B,D); None means the initial (zero) state.
    """

    camera: Tensor | None = None
    path_image: Tensor | None = None
    lidar: Tensor | None = None
    planned_path: Tensor | None = None
    occlusion_labels: Tensor | None = None
    state: Tensor | None = None

    def _frames(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "state"}

    @property
    def is_window(self) -> bool:
        """True for (B, S, ...) inputs."""
        name, value = next((n, v) for n, v in self._frames().items() if v is not None)
        return value.dim() == STEP_DIMS[name] + 1

    def window_shape(self) -> tuple[int, int]:
        """(B, S) of a window."""
        first = next(value for value in self._frames().values() if value is not None)
        return first.shape[0], first.shape[1]

    def at(self, index: int) -> "StepInputs":
        """Step ``index`` of a window (state kept)."""
        return StepInputs(**_map_tensors(self._frames(), lambda t: t[:, index]), state=self.state)

    def flatten_window(self) -> "StepInputs":
        """All B*S frames of a window as one batch, without state."""
        return StepInputs(**_map_tensors(self._frames(), lambda t: t.flatten(0, 1)))

    def to(self, *args, **kwargs) -> "StepInputs":
        """Every tensor moved like ``Tensor.to``."""
        return StepInputs(**_map_tensors(vars(self), lambda t: t.to(*args, **kwargs)))


@dataclass
class StepOutputs:
    """Outputs of one step, (B, ...), or of a window, (B, S, ...) (``next_state`` is the last one then).

    failure_logits / failure_probs: (B,T), probability of failure at each of the next T steps.
    occlusion_logits / occlusion_probs: (B, len(occlusion_sensors)) or None.
    attention: (B, heads, tokens, tokens), each row sums to 1; tokens named by attention_tokens.
    next_state: state for the next step (B,D), or None for a stateless model.
    aux_losses: per-sample loss terms of the model itself, (B,): svae_reconstruction, svae_kl.
    """

    failure_logits: Tensor
    occlusion_logits: Tensor | None = None
    occlusion_sensors: tuple[str, ...] = ()
    attention: Tensor | None = None
    attention_tokens: tuple[str, ...] = ()
    next_state: Tensor | None = None
    aux_losses: dict[str, Tensor] = field(default_factory=dict)
    failure_probs: Tensor = field(init=False)
    occlusion_probs: Tensor | None = field(init=False)

    def __post_init__(self):
        self.failure_probs = torch.sigmoid(self.failure_logits)
        self.occlusion_probs = None if self.occlusion_logits is None else torch.sigmoid(self.occlusion_logits)

    def _init_values(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.init}

    @classmethod
    def stack(cls, steps: list["StepOutputs"]) -> "StepOutputs":
        """Window outputs (B, S, ...) from a list of S step outputs."""
        values = steps[0]._init_values()
        for name, value in values.items():
            if isinstance(value, Tensor) and name != "next_state":
                values[name] = torch.stack([getattr(step, name) for step in steps], dim=1)
        values["aux_losses"] = {
            key: torch.stack([step.aux_losses[key] for step in steps], dim=1) for key in values["aux_losses"]
        }
        values["next_state"] = steps[-1].next_state
        return cls(**values)

    def unflatten(self, batch: int, length: int) -> "StepOutputs":
        """Window outputs (B, S, ...) from outputs of B*S flattened frames."""
        return StepOutputs(**_map_tensors(self._init_values(), lambda t: t.unflatten(0, (batch, length))))


class StepShape:
    """What a step model reads and gives, as its callers see it (a StepModel, or an exported file
    loaded back by roar_lab.export).

    inputs: the StepInputs fields ``step`` reads (besides ``state``).
    state_size: width of the recurrent state; 0 for a stateless model.
    occlusion_sensors: sensors whose occlusion the model predicts (columns of occlusion_logits).
    """

    inputs: tuple[str, ...] = ()
    state_size: int = 0
    occlusion_sensors: tuple[str, ...] = ()

    @property
    def is_recurrent(self) -> bool:
        """True when outputs depend on the state passed in (carry next_state from step to step)."""
        return self.state_size > 0

    @property
    def consumes_occlusion_labels(self) -> bool:
        """True when step needs StepInputs.occlusion_labels, at test time too."""
        return "occlusion_labels" in self.inputs

    @property
    def predicts_occlusion(self) -> bool:
        return bool(self.occlusion_sensors)


class StepModel(StepShape, nn.Module):
    """Base of every model. Subclasses set the attributes below (and StepShape's) and write
    ``encode`` and ``fuse``.

    attention_tokens: names of the tokens of ``StepOutputs.attention``.
    camera_trunk: the frozen ``CameraTrunk``.
    """

    attention_tokens: tuple[str, ...] = ()

    def __init__(self, horizon: int):
        super().__init__()
        self.horizon = horizon

    def encode(self, inputs: StepInputs) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        """Per-frame features and per-frame auxiliary losses of a batch of frames."""
        raise NotImplementedError

    def fuse(self, features: dict[str, Tensor], state: Tensor | None) -> StepOutputs:
        """Outputs (without aux_losses) from features of one step and the previous state."""
        raise NotImplementedError

    def initial_state(self, batch_size: int) -> Tensor | None:
        """Zero state (B, state_size) on the model's device, or None for a stateless model."""
        if not self.is_recurrent:
            return None
        weight = next(self.parameters())
        return weight.new_zeros(batch_size, self.state_size)

    @torch.no_grad()
    def encode_camera(self, images: Tensor) -> Tensor:
        """Frozen trunk features (B,64,4,5) of images (B,3,240,320), to cache and pass as ``camera``."""
        return self.camera_trunk(images)

    def _check(self, inputs: StepInputs) -> None:
        missing = [name for name in self.inputs if getattr(inputs, name) is None]
        if missing:
            raise ValueError(f"{type(self).__name__} needs StepInputs fields {missing}")

    def _state(self, inputs: StepInputs, batch_size: int) -> Tensor | None:
        if not self.is_recurrent:
            return None
        return inputs.state if inputs.state is not None else self.initial_state(batch_size)

    def step(self, inputs: StepInputs) -> StepOutputs:
        """One time step on (B, ...) inputs."""
        self._check(inputs)
        features, aux_losses = self.encode(inputs)
        batch_size = next(iter(features.values())).shape[0]
        outputs = self.fuse(features, self._state(inputs, batch_size))
        outputs.aux_losses = aux_losses
        return outputs

    def forward(self, inputs: StepInputs) -> StepOutputs:
        """``forward_sequence`` for a window, ``step`` otherwise (call ``model(inputs)`` under DDP)."""
        return self.forward_sequence(inputs) if inputs.is_window else self.step(inputs)

    def forward_sequence(self, inputs: StepInputs) -> StepOutputs:
        """A (B, S, ...) window, state carried from step to step starting from inputs.state."""
        self._check(inputs)
        batch, length = inputs.window_shape()
        features, aux_losses = self.encode(inputs.flatten_window())
        if not self.is_recurrent:
            outputs = self.fuse(features, None)
            outputs.aux_losses = aux_losses
            return outputs.unflatten(batch, length)
        features = _map_tensors(features, lambda t: t.unflatten(0, (batch, length)))
        state = self._state(inputs, batch)
        steps = []
        for index in range(length):
            step_outputs = self.fuse({name: value[:, index] for name, value in features.items()}, state)
            state = step_outputs.next_state
            steps.append(step_outputs)
        outputs = StepOutputs.stack(steps)
        outputs.aux_losses = _map_tensors(aux_losses, lambda t: t.unflatten(0, (batch, length)))
        return outputs
