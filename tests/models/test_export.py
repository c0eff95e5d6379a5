"""Deployment: ROAR's step through torch.export gives the eager outputs, state carried over two steps."""

import dataclasses

import pytest
import torch

from roar_lab.models import TensorStep, VisNavNet, export_step

from .conftest import make_model, random_inputs


@pytest.mark.parametrize("image_downscale", [1, 2], ids=["full_resolution", "half_resolution"])
def test_roar_step_exports_and_matches_eager(image_downscale):
    trunk = VisNavNet(image_downscale).state_dict()
    model = make_model("roar", {}, trunk_checkpoint=trunk).eval()
    example = random_inputs(1, images=True)
    program = export_step(model, example)
    exported = program.module()
    names = TensorStep(model).input_names
    assert names == ("camera", "path_image", "lidar", "state")
    state_eager = state_exported = model.initial_state(1)
    for seed in (1, 2):
        inputs = random_inputs(1, images=True, seed=seed)
        with torch.no_grad():
            eager = model.step(dataclasses.replace(inputs, state=state_eager))
            result = exported(*(getattr(inputs, n) for n in names[:-1]), state_exported)
        torch.testing.assert_close(result["failure_probs"], eager.failure_probs)
        torch.testing.assert_close(result["occlusion_probs"], eager.occlusion_probs)
        torch.testing.assert_close(result["next_state"], eager.next_state)
        state_eager, state_exported = eager.next_state, result["next_state"]
