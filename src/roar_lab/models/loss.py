"""Training loss (paper eq. 3): L = L_SVAE + alpha L_anomaly + beta L_camera_occ + gamma L_lidar_occ.

L_SVAE is the summed squared reconstruction error plus the KL divergence; the other terms are summed
binary cross-entropies (on logits). Every term is divided by the number of samples: the batch size
for a step, B*S for a (B, S) window. Terms a model does not produce are zero.
"""

import torch.nn.functional as F
from torch import Tensor

from .interface import OCCLUSION_SENSORS, StepOutputs

ALPHA = 6.21  # paper Sec. III-C, from PAAD (0.01 x number of training batches)
BETA = GAMMA = 0.1 * ALPHA  # paper Sec. III-C


def compute_loss(
    outputs: StepOutputs,
    failure_labels: Tensor,
    occlusion_labels: Tensor | None = None,
    alpha: float = ALPHA,
    beta: float = BETA,
    gamma: float = GAMMA,
) -> dict[str, Tensor]:
    """Total loss and its terms, each per sample.

    failure_labels: (..., T) in {0, 1}, shaped like outputs.failure_logits.
    occlusion_labels: (..., 2) [camera, lidar]; needed when the model predicts occlusion.
    """
    samples = failure_labels.shape[:-1].numel()
    zero = outputs.failure_logits.new_zeros(())
    svae = sum((term.sum() for term in outputs.aux_losses.values()), zero)
    anomaly = F.binary_cross_entropy_with_logits(outputs.failure_logits, failure_labels.to(zero.dtype), reduction="sum")
    occlusion = {sensor: zero for sensor in OCCLUSION_SENSORS}
    if outputs.occlusion_logits is not None:
        if occlusion_labels is None:
            raise ValueError("the model predicts occlusion: occlusion_labels are needed")
        for column, sensor in enumerate(outputs.occlusion_sensors):
            labels = occlusion_labels[..., OCCLUSION_SENSORS.index(sensor)].to(zero.dtype)
            logits = outputs.occlusion_logits[..., column]
            occlusion[sensor] = F.binary_cross_entropy_with_logits(logits, labels, reduction="sum")
    total = svae + alpha * anomaly + beta * occlusion["camera"] + gamma * occlusion["lidar"]
    terms = {"loss": total, "svae": svae, "anomaly": anomaly,
             "camera_occlusion": occlusion["camera"], "lidar_occlusion": occlusion["lidar"]}
    return {name: value / samples for name, value in terms.items()}
