"""The planned-path branch computes in channels-last layout what it would in NCHW."""

import torch
import torch.nn.functional as F

from roar_lab.models.blocks import PathCNN, crop_path_roi


def test_channels_last_branch_matches_nchw():
    torch.manual_seed(0)
    net = PathCNN()
    images = (torch.rand(6, 1, 240, 320) > 0.95).float()
    nchw = F.relu(net.fc(net.convs(crop_path_roi(images).contiguous()).flatten(1)))
    features = net(images)
    assert features.is_contiguous()
    torch.testing.assert_close(features, nchw, rtol=1e-5, atol=1e-6)
    crops = crop_path_roi(images).contiguous()
    torch.testing.assert_close(net(crops), nchw, rtol=1e-5, atol=1e-6)
