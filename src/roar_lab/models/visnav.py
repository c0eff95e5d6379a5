"""Visual-navigation net for pretraining the camera trunk: image -> [robot heading, distance ratio].

ResNet-18 trunk, 3x3 stride-2 conv 512->64 (64 x 4 x 5 = 1280), fc 1280->64, dropout 0.5, fc 64->2,
with the reference's module names (features, conv, fc, dropout, reg) so its checkpoints load. With
``image_downscale=2`` the trunk sees the image at half resolution (``VisNavTrunk``).
"""

from pathlib import Path

from torch import Tensor, nn

from .resnet import CameraTrunk, VisNavTrunk, visnav_state_dict


class VisNavNet(VisNavTrunk):
    def __init__(self, image_downscale: int = 1):
        super().__init__(image_downscale)
        self.fc = nn.Linear(64 * 4 * 5, 64)
        self.dropout = nn.Dropout(0.5)
        self.reg = nn.Linear(64, 2)

    def forward(self, images: Tensor) -> Tensor:
        """(B,3,240,320) ImageNet-normalised images -> (B,2) [heading, distance ratio]."""
        return self.reg(self.dropout(self.fc(self.trunk_features(images).flatten(1))))

    def load_pretrained(self, checkpoint: str | Path | dict) -> list[str]:
        """Load a checkpoint of any layout ``visnav_state_dict`` reads; returns the keys left as they were."""
        missing, unexpected = self.load_state_dict(visnav_state_dict(checkpoint), strict=False)
        if unexpected:
            raise ValueError(f"unexpected keys in checkpoint: {unexpected}")
        return missing

    def to_camera_trunk(self) -> CameraTrunk:
        """A frozen CameraTrunk holding this net's trunk and conv weights."""
        return CameraTrunk(self.state_dict())
