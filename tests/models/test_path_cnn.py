"""The planned-path branch computes, channels-last and with each pool before its ReLU, what the
reference's order (conv, ReLU, pool) computes in NCHW."""

import copy

import torch
import torch.nn as nn
import torch.nn.functional as F

from roar_lab.models.blocks import PathCNN, crop_path_roi


def reference_order(net: PathCNN) -> nn.Sequential:
    """The same layers in the reference's order: conv, ReLU, max-pool."""
    convs = [layer for layer in net.convs if isinstance(layer, nn.Conv2d)]
    pools = [layer for layer in net.convs if isinstance(layer, nn.MaxPool2d)]
    return nn.Sequential(*(module for conv, pool in zip(convs, pools) for module in (conv, nn.ReLU(), pool)))


def path_images(count: int) -> torch.Tensor:
    return (torch.rand(count, 1, 240, 320) > 0.95).float()


def test_channels_last_branch_matches_nchw():
    torch.manual_seed(0)
    net = PathCNN()
    images = path_images(6)
    nchw = F.relu(net.fc(reference_order(net)(crop_path_roi(images).contiguous()).flatten(1)))
    features = net(images)
    assert features.is_contiguous()
    torch.testing.assert_close(features, nchw, rtol=1e-5, atol=1e-6)
    crops = crop_path_roi(images).contiguous()
    torch.testing.assert_close(net(crops), nchw, rtol=1e-5, atol=1e-6)


def test_pool_before_relu_is_exact():
    """Values and gradients equal bit for bit in the same layout, ties and all-negative windows
    included (empty path regions give a constant bias there)."""
    torch.manual_seed(1)
    net = PathCNN()
    with torch.no_grad():
        net.convs[0].bias.fill_(-0.05)
    reference = copy.deepcopy(net)
    reference.convs = reference_order(reference)
    roi = crop_path_roi(path_images(4)).to(memory_format=torch.channels_last)
    outputs = []
    for model in (net, reference):
        model.zero_grad()
        features = F.relu(model.fc(model.convs(roi).flatten(1)))
        (features * torch.arange(features.shape[1])).sum().backward()
        outputs.append((features.detach(), [parameter.grad.clone() for parameter in model.parameters()]))
    (features, grads), (expected, expected_grads) = outputs
    assert torch.equal(features, expected)
    assert all(torch.equal(grad, expected_grad) for grad, expected_grad in zip(grads, expected_grads))
    assert [name for name, _ in net.named_parameters()] == [name for name, _ in reference.named_parameters()]
