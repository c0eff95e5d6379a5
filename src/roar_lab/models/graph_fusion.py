"""Graph Fusion baseline (GrASPE-like, paper Sec. IV-A).

Nodes [state, path, camera, lidar] (64 each). Every node has a self-loop; the edge from node j to
node i weighs the reliability of j, 1 - occlusion label for camera and LiDAR, 1 for path and state,
so an occluded sensor sends nothing. Two GCN layers (ReLU) and one 8-head GATv2 layer follow; the new
state is hardtanh(state node output, -10, 10) and the four node outputs (256) feed the prediction head.
The occlusion labels are an input at test time too.
"""

import torch
import torch.nn.functional as F
from torch import Tensor

from .blocks import FEATURE_SIZE, CameraHead, LidarSVAE, PathCNN, PredictionHead
from .graph import GATv2Layer, GCNLayer
from .interface import StepInputs, StepModel, StepOutputs
from .resnet import CameraTrunk
from .roar import STATE_LIMIT


def sensor_graph(occlusion_labels: Tensor) -> Tensor:
    """Adjacency (B,4,4) over [state, path, camera, lidar] from occlusion labels (B,2) [camera, lidar]."""
    reliability = 1 - occlusion_labels
    ones = torch.ones_like(reliability)
    node_reliability = torch.cat([ones, reliability], dim=1)  # state, path, camera, lidar
    adjacency = node_reliability.unsqueeze(1).expand(-1, 4, -1)
    eye = torch.eye(4, dtype=torch.bool, device=adjacency.device)
    return torch.where(eye, 1.0, adjacency)


class GraphFusion(StepModel):
    inputs = ("camera", "path_image", "lidar", "occlusion_labels")
    state_size = FEATURE_SIZE
    attention_tokens = ("state", "path", "camera", "lidar")

    def __init__(self, horizon: int = 10, heads: int = 8, trunk_checkpoint: str | None = None):
        super().__init__(horizon)
        self.camera_trunk = CameraTrunk(trunk_checkpoint)
        self.camera_head = CameraHead()
        self.path_cnn = PathCNN()
        self.lidar_svae = LidarSVAE()
        self.gcn1 = GCNLayer(FEATURE_SIZE, FEATURE_SIZE)
        self.gcn2 = GCNLayer(FEATURE_SIZE, FEATURE_SIZE)
        self.gat = GATv2Layer(FEATURE_SIZE, FEATURE_SIZE, heads)
        self.head = PredictionHead(4 * FEATURE_SIZE, horizon)

    def encode(self, inputs: StepInputs) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        lidar, aux_losses = self.lidar_svae(inputs.lidar)
        return {
            "path": self.path_cnn(inputs.path_image),
            "camera": self.camera_head(self.camera_trunk.features_of(inputs.camera)),
            "lidar": lidar,
            "occlusion_labels": inputs.occlusion_labels.to(lidar.dtype),
        }, aux_losses

    def fuse(self, features: dict[str, Tensor], state: Tensor) -> StepOutputs:
        nodes = torch.stack([state, features["path"], features["camera"], features["lidar"]], dim=1)
        adjacency = sensor_graph(features["occlusion_labels"])
        nodes = F.relu(self.gcn1(nodes, adjacency))
        nodes = F.relu(self.gcn2(nodes, adjacency))
        nodes, attention = self.gat(nodes, adjacency)
        return StepOutputs(
            failure_logits=self.head(nodes.flatten(1)),
            attention=attention,
            attention_tokens=self.attention_tokens,
            next_state=F.hardtanh(nodes[:, 0], -STATE_LIMIT, STATE_LIMIT),
        )
