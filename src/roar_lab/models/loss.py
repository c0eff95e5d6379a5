"""Training loss (paper eq. 3): L = L_SVAE + alpha L_anomaly + beta L_camera_occ + gamma L_lidar_occ.

L_SVAE is the summed squared reconstruction error plus the KL divergence; the other terms are summed
binary cross-entropies (on logits). Every term is divided by the number of samples: the batch size
for a step, B*S for a (B, S) window, or the frames a `frame_mask` keeps (a padded window's own
frames). Terms a model does not produce are zero.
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
    frame_mask: Tensor | None = None,
) -> dict[str, Tensor]:
    """Total loss and its terms, each per sample.

    failure_labels: (..., T) in {0, 1}, shaped like outputs.failure_logits.
    occlusion_labels: (..., 2) [camera, lidar]; needed when the model predicts occlusion.
    frame_mask: (...) 1 for the samples that count, 0 for padding; None: every sample counts.
    """
    zero = outputs.failure_logits.new_zeros(())
    keep = None if frame_mask is None or bool(frame_mask.all()) else frame_mask.to(zero.dtype)
    samples = failure_labels.shape[:-1].numel() if keep is None else keep.sum()

    def kept_sum(per_sample: Tensor) -> Tensor:
        """Sum over the kept samples of (...) or (..., T) values."""
        if keep is None:
            return per_sample.sum()
        return (per_sample * (keep if per_sample.dim() == keep.dim() else keep[..., None])).sum()

    svae = sum((kept_sum(term) for term in outputs.aux_losses.values()), zero)
    anomaly = kept_sum(F.binary_cross_entropy_with_logits(
        outputs.failure_logits, failure_labels.to(zero.dtype), reduction="none"))
    occlusion = {sensor: zero for sensor in OCCLUSION_SENSORS}
    if outputs.occlusion_logits is not None:
        if occlusion_labels is None:
            raise ValueError("the model predicts occlusion: occlusion_labels are needed")
        for column, sensor in enumerate(outputs.occlusion_sensors):
            labels = occlusion_labels[..., OCCLUSION_SENSORS.index(sensor)].to(zero.dtype)
            logits = outputs.occlusion_logits[..., column]
            occlusion[sensor] = kept_sum(F.binary_cross_entropy_with_logits(logits, labels,
                                                                            reduction="none"))
    total = svae + alpha * anomaly + beta * occlusion["camera"] + gamma * occlusion["lidar"]
    terms = {"loss": total, "svae": svae, "anomaly": anomaly,
             "camera_occlusion": occlusion["camera"], "lidar_occlusion": occlusion["lidar"]}
    return {name: value / samples for name, value in terms.items()}
