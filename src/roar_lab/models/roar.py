"""ROAR (paper Sec. III-B): occlusion-aware attention fusion with a recurrent latent state.

Keys and values are the tokens [state, path, camera, lidar]; the queries are the same tokens except
the state's, which is the occlusion-biased feature [o_camera, o_lidar] taken from the first layer of
the two occlusion heads. The new state is hardtanh(first attention output, -10, 10); the four
attention outputs (256) feed the prediction head.

Options:
- image_only=True gives IO-ROAR: no LiDAR branch, tokens [state, path, camera], state query
  [o_camera, o_camera].
- ablation (paper Table III): "no_state" (state always zero), "no_occlusion" (no occlusion heads, the
  state query is the state itself, i.e. Q = K = V), "fixed_occlusion" (no occlusion heads, the state
  query is the automatic occlusion labels, each repeated to the width of o_*).
- reset_state=True (settable on a trained model) zeroes the incoming state at every step: the paper's
  "reset-state ROAR" of the qualitative comparison.
"""

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .blocks import FEATURE_SIZE, AttentionFusion, CameraHead, LidarSVAE, OcclusionHead, PathCNN, PredictionHead
from .interface import OCCLUSION_SENSORS, StepInputs, StepModel, StepOutputs
from .resnet import CameraTrunk

ABLATIONS = ("none", "no_state", "no_occlusion", "fixed_occlusion")
STATE_LIMIT = 10.0  # paper: hardtanh with limits -10 and 10
OCCLUSION_FEATURE_SIZE = 32  # paper: first occlusion-head layer has 32 outputs
HEADS = 8  # paper: 8 attention heads


class ROAR(StepModel):
    def __init__(
        self,
        horizon: int = 10,
        image_only: bool = False,
        ablation: str = "none",
        reset_state: bool = False,
        trunk_checkpoint: str | None = None,
    ):
        super().__init__(horizon)
        if ablation not in ABLATIONS:
            raise ValueError(f"ablation must be one of {ABLATIONS}, got {ablation!r}")
        self.ablation = ablation
        self.reset_state = reset_state
        self.sensors = ("camera",) if image_only else ("camera", "lidar")
        labels = ("occlusion_labels",) if ablation == "fixed_occlusion" else ()
        self.inputs = ("camera", "path_image") + self.sensors[1:] + labels
        self.state_size = 0 if ablation == "no_state" else FEATURE_SIZE
        self.occlusion_sensors = self.sensors if ablation in ("none", "no_state") else ()
        self.attention_tokens = ("state", "path") + self.sensors

        self.camera_trunk = CameraTrunk(trunk_checkpoint)
        self.camera_head = CameraHead()
        self.path_cnn = PathCNN()
        self.lidar_svae = None if image_only else LidarSVAE()
        self.occlusion_heads = nn.ModuleDict({sensor: OcclusionHead() for sensor in self.occlusion_sensors})
        self.attention = AttentionFusion(HEADS)
        self.head = PredictionHead(FEATURE_SIZE * len(self.attention_tokens), horizon)

    def encode(self, inputs: StepInputs) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        features = {
            "path": self.path_cnn(inputs.path_image),
            "camera": self.camera_head(self.camera_trunk.features_of(inputs.camera)),
        }
        aux_losses = {}
        if self.lidar_svae is not None:
            features["lidar"], aux_losses = self.lidar_svae(inputs.lidar)
        if self.ablation == "fixed_occlusion":
            features["occlusion_labels"] = inputs.occlusion_labels
        return features, aux_losses

    def fuse(self, features: dict[str, Tensor], state: Tensor | None) -> StepOutputs:
        occlusion = {sensor: self.occlusion_heads[sensor](features[sensor]) for sensor in self.occlusion_sensors}
        if state is None or self.reset_state:
            state = features["camera"].new_zeros(features["camera"].shape[0], FEATURE_SIZE)
        tokens = torch.stack([state, features["path"], *(features[s] for s in self.sensors)], dim=1)
        state_query = self.state_query(features, occlusion, state)
        queries = torch.cat([state_query.unsqueeze(1), tokens[:, 1:]], dim=1)
        attended, attention = self.attention(queries, tokens)
        return StepOutputs(
            failure_logits=self.head(attended.flatten(1)),
            occlusion_logits=torch.stack([logit for _, logit in occlusion.values()], -1) if occlusion else None,
            occlusion_sensors=self.occlusion_sensors,
            attention=attention,
            attention_tokens=self.attention_tokens,
            next_state=F.hardtanh(attended[:, 0], -STATE_LIMIT, STATE_LIMIT) if self.is_recurrent else None,
        )

    def state_query(self, features: dict[str, Tensor], occlusion: dict, state: Tensor) -> Tensor:
        """Query of the state token (B, 64), per the ablation."""
        if self.ablation == "no_occlusion":
            return state
        if self.ablation == "fixed_occlusion":
            columns = [OCCLUSION_SENSORS.index(sensor) for sensor in self.sensors]
            labels = features["occlusion_labels"][:, columns].to(state.dtype)
            query = labels.repeat_interleave(OCCLUSION_FEATURE_SIZE, dim=1)
        else:
            query = torch.cat([occlusion[sensor][0] for sensor in self.sensors], dim=1)
        return query.repeat(1, FEATURE_SIZE // query.shape[1])
