"""The loss of paper eq. 3, checked against a direct computation."""

import math

import pytest
import torch

from roar_lab.models import ALPHA, BETA, GAMMA, StepOutputs, compute_loss


def bce_sum(probs, labels):
    return -(labels * probs.log() + (1 - labels) * (1 - probs).log()).sum()


def outputs(lead, sensors=("camera", "lidar")):
    torch.manual_seed(0)
    return StepOutputs(
        failure_logits=torch.randn(*lead, 10),
        occlusion_logits=torch.randn(*lead, len(sensors)),
        occlusion_sensors=sensors,
        aux_losses={"svae_reconstruction": torch.rand(lead), "svae_kl": torch.rand(lead)},
    )


def test_paper_weights():
    assert ALPHA == 6.21 and math.isclose(BETA, 0.621) and math.isclose(GAMMA, 0.621)


@pytest.mark.parametrize("lead", [(4,), (2, 3)])
def test_matches_direct_computation(lead):
    out = outputs(lead)
    failures = torch.randint(0, 2, (*lead, 10)).float()
    occlusion = torch.randint(0, 2, (*lead, 2)).float()
    terms = compute_loss(out, failures, occlusion, alpha=2.0, beta=0.5, gamma=0.25)
    samples = math.prod(lead)
    svae = (out.aux_losses["svae_reconstruction"].sum() + out.aux_losses["svae_kl"].sum()) / samples
    anomaly = bce_sum(out.failure_probs, failures) / samples
    camera = bce_sum(out.occlusion_probs[..., 0], occlusion[..., 0]) / samples
    lidar = bce_sum(out.occlusion_probs[..., 1], occlusion[..., 1]) / samples
    torch.testing.assert_close(terms["loss"], svae + 2.0 * anomaly + 0.5 * camera + 0.25 * lidar)
    torch.testing.assert_close(terms["anomaly"], anomaly)
    torch.testing.assert_close(terms["lidar_occlusion"], lidar)


def test_image_only_has_no_lidar_occlusion_term():
    out = outputs((4,), sensors=("camera",))
    occlusion = torch.tensor([[1.0, 0.0]] * 4)
    terms = compute_loss(out, torch.zeros(4, 10), occlusion)
    torch.testing.assert_close(terms["camera_occlusion"], bce_sum(out.occlusion_probs[:, 0], occlusion[:, 0]) / 4)
    assert terms["lidar_occlusion"] == 0


def test_stateless_model_without_occlusion_needs_no_labels():
    out = StepOutputs(failure_logits=torch.randn(4, 10))
    terms = compute_loss(out, torch.ones(4, 10))
    torch.testing.assert_close(terms["loss"], ALPHA * bce_sum(out.failure_probs, torch.ones(4, 10)) / 4)


def test_occlusion_predictions_need_labels():
    with pytest.raises(ValueError, match="occlusion_labels"):
        compute_loss(outputs((2,)), torch.zeros(2, 10))
