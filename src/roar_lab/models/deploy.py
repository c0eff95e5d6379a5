"""Plain-tensor wrapper of ``step`` for deployment with torch.export (or TorchScript tracing)."""

import torch
from torch import Tensor, nn

from .interface import StepInputs, StepModel


class TensorStep(nn.Module):
    """``forward(*tensors)`` = ``model.step`` on tensors in the order of ``input_names``.

    input_names: the model's inputs, then ``state`` for a recurrent model. Returns a dict with
    failure_probs and, when the model gives them, occlusion_probs, attention and next_state.
    """

    def __init__(self, model: StepModel):
        super().__init__()
        self.model = model
        self.input_names = model.inputs + (("state",) if model.is_recurrent else ())

    def forward(self, *tensors: Tensor) -> dict[str, Tensor]:
        outputs = self.model.step(StepInputs(**dict(zip(self.input_names, tensors))))
        values = {
            "failure_probs": outputs.failure_probs,
            "occlusion_probs": outputs.occlusion_probs,
            "attention": outputs.attention,
            "next_state": outputs.next_state,
        }
        return {name: value for name, value in values.items() if value is not None}


def export_step(model: StepModel, example: StepInputs) -> torch.export.ExportedProgram:
    """torch.export of the model's step (in eval mode) for inputs shaped like ``example``.

    Call ``program.module()(*tensors)`` with tensors in the order of ``TensorStep(model).input_names``.
    """
    wrapper = TensorStep(model.eval())
    if model.is_recurrent and example.state is None:
        example = StepInputs(**{**vars(example), "state": model.initial_state(example.camera.shape[0])})
    tensors = tuple(getattr(example, name) for name in wrapper.input_names)
    return torch.export.export(wrapper, tensors)
