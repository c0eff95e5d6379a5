"""The planned-path branch's cost in a training step, in both memory formats, on this machine.

    python experiments/benchmarks/bench_path_cnn.py [--frames 256] [--threads 1] [--rounds 5]

Every model but CNN-LSTM and NMFNet encodes each frame's planned-path image (the 128 x 320
region of interest) with ``PathCNN``: three strided convolutions and max-pools on an image with
one channel. A training batch of the `cpu` scale holds 8 windows of 32 frames, 256 images,
and most of a step's time goes there. This times the branch's forward and backward pass on
such a batch (plans drawn as ``rasterise_path`` draws them) with the image in the default
(NCHW) layout and in channels-last, which ``PathCNN.forward`` uses: a one-channel NCHW image
also counts as channels-last contiguous, so only ``Tensor.to(memory_format=...)`` re-strides
it and makes the convolutions run channels-last. The two layouts give the same outputs and
gradients up to rounding (printed). Rounds alternate the layouts so that drift in the
machine's speed falls on both alike; each figure is the median over the rounds.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch
import torch.nn.functional as F

from roar_lab.data.preprocess import PreprocessConfig, rasterise_path
from roar_lab.experiments.machine import cpu_name
from roar_lab.models.blocks import PathCNN

LAYOUTS = {"NCHW": torch.contiguous_format, "channels-last": torch.channels_last}


def path_images(frames: int, seed: int = 0) -> torch.Tensor:
    """(frames, 1, 128, 320) images of plans 1.8 m ahead that bend left or right by up to 0.3 m."""
    rng = np.random.default_rng(seed)
    config = PreprocessConfig()
    along_m = np.linspace(0.2, 1.8, 10)
    images = []
    for _ in range(frames):
        lateral_m = rng.uniform(-0.3, 0.3) * (along_m / along_m[-1]) ** 2
        images.append(rasterise_path(np.stack([along_m, lateral_m], axis=1), config))
    return torch.from_numpy(np.stack(images))


def forward_backward(net: PathCNN, images: torch.Tensor, layout) -> tuple[torch.Tensor, list]:
    """The branch's feature and its parameters' gradients, the image in `layout`."""
    net.zero_grad()
    features = F.relu(net.fc(net.convs(images.to(memory_format=layout)).flatten(1)))
    features.sum().backward()
    return features.detach(), [parameter.grad.clone() for parameter in net.parameters()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=256, help="images in a batch (8 x 32)")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads (the cpu scale trains single-threaded)")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    net, images = PathCNN(), path_images(args.frames)
    seconds = {name: [] for name in LAYOUTS}
    for round_index in range(args.rounds + 1):
        for name, layout in LAYOUTS.items():
            start = time.perf_counter()
            forward_backward(net, images, layout)
            if round_index:  # the first round warms up
                seconds[name].append(time.perf_counter() - start)
    reference, reference_grads = forward_backward(net, images, torch.contiguous_format)
    features, grads = forward_backward(net, images, torch.channels_last)
    print(f"torch {torch.__version__}, {args.threads} thread(s), {cpu_name()}; PathCNN forward "
          f"and backward on {args.frames} path images, median of {args.rounds} rounds")
    for name in LAYOUTS:
        print(f"{name:>14}: {statistics.median(seconds[name]):.3f} s")
    print(f"speed-up of channels-last: "
          f"{statistics.median(seconds['NCHW']) / statistics.median(seconds['channels-last']):.1f}x")
    gradient_error = max(float((a - b).abs().max() / a.abs().max().clamp_min(1e-12))
                         for a, b in zip(reference_grads, grads))
    print(f"largest difference: features {float((reference - features).abs().max()):.1e}, "
          f"gradients {gradient_error:.1e} (relative to each gradient's largest entry)")


if __name__ == "__main__":
    main()
