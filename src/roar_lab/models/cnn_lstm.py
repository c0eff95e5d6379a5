"""CNN-LSTM baseline (LaND / BADGR): image features set the initial state of an action-conditioned LSTM.

The camera feature (same frozen trunk and head as ROAR) is mapped to the LSTM's (h0, c0); the LSTM
then reads the first T planned poses one per step, and each output gives the failure logit of that
future step. Stateless across frames: the LSTM runs over the horizon, not over time.
"""

from torch import Tensor, nn

from .blocks import FEATURE_SIZE, CameraHead, first_poses
from .interface import StepInputs, StepModel, StepOutputs
from .resnet import CameraTrunk


class CNNLSTM(StepModel):
    inputs = ("camera", "planned_path")

    def __init__(
        self, horizon: int = 10, hidden_size: int = 64, action_size: int = 32, trunk_checkpoint: str | None = None
    ):
        super().__init__(horizon)
        self.camera_trunk = CameraTrunk(trunk_checkpoint)
        self.camera_head = CameraHead()
        self.initial_lstm_state = nn.Linear(FEATURE_SIZE, 2 * hidden_size)
        self.action_embedding = nn.Sequential(nn.Linear(2, action_size), nn.ReLU())
        self.lstm = nn.LSTM(action_size, hidden_size, batch_first=True)
        self.out = nn.Linear(hidden_size, 1)

    def encode(self, inputs: StepInputs) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        camera = self.camera_head(self.camera_trunk.features_of(inputs.camera))
        return {"camera": camera, "planned_path": first_poses(inputs.planned_path, self.horizon)}, {}

    def fuse(self, features: dict[str, Tensor], state: None) -> StepOutputs:
        hidden, cell = self.initial_lstm_state(features["camera"]).unsqueeze(0).chunk(2, dim=-1)
        actions = self.action_embedding(features["planned_path"])
        outputs, _ = self.lstm(actions, (hidden.contiguous(), cell.contiguous()))
        return StepOutputs(failure_logits=self.out(outputs).squeeze(-1))
