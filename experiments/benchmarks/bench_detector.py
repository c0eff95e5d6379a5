"""End-to-end latency of one Detector step at batch 1, against a bare PAAD forward pass.

A detector step is: JPEG decode and ImageNet normalisation, path rasterisation, LiDAR checks and
normalisation, the model step, the score and the alarm filter. The target is a full ROAR
step under 1.1x a bare PAAD forward (model.step on ready tensors), i.e. pre-processing nearly free.
Cells run in interleaved rounds so that drift in the machine's speed falls on all cells alike.

    python experiments/benchmarks/bench_detector.py
    python experiments/benchmarks/bench_detector.py --steps 120 --threads 2
"""

import argparse
import statistics
import time

import cv2
import numpy as np
import torch

from roar_lab.data.preprocess import PreprocessConfig
from roar_lab.detect import Detector
from roar_lab.detect.inputs import camera_input, path_input, scan_input
from roar_lab.models import StepInputs, build_model

AUTONOMOUS = 2
P95 = 95


def camera_jpeg(seed: int = 0) -> bytes:
    """A 320x240 JPEG about the size of a field camera frame (smooth shapes and a little noise)."""
    rng = np.random.default_rng(seed)
    image = cv2.resize(rng.integers(40, 200, (12, 16, 3), dtype=np.uint8), (320, 240),
                       interpolation=cv2.INTER_CUBIC)
    image = cv2.add(image, rng.integers(0, 12, image.shape, dtype=np.uint8))
    return cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes()


def messages():
    ranges = np.random.default_rng(1).uniform(0.3, 8.0, 1081).astype(np.float32)
    x = np.linspace(0.2, 2.0, 10)
    return camera_jpeg(), ranges, np.stack([x, 0.05 * x ** 2], axis=1)


def bare_forward(model):
    """model.step on tensors already pre-processed (what the model alone costs)."""
    inputs = StepInputs(camera=torch.randn(1, 3, 240, 320), path_image=torch.rand(1, 1, 128, 320),
                        lidar=torch.rand(1, 1081), planned_path=torch.randn(1, 10, 2),
                        occlusion_labels=torch.zeros(1, 2), state=model.initial_state(1))

    def run(_):
        outputs = model.step(inputs)
        inputs.state = outputs.next_state
    return run


def detector_step(model):
    detector, (jpeg, ranges, path) = Detector(model), messages()

    def run(index):
        detector.step(jpeg, ranges, path, AUTONOMOUS, stamp_s=0.1 * index)
    return run


def preprocessing_only():
    config, (jpeg, ranges, path) = PreprocessConfig(), messages()

    def run(_):
        camera_input(jpeg, config)
        scan_input(ranges, config, 1081)
        path_input(path, config)
    return run


class Cell:
    def __init__(self, run, warmup: int):
        self.run, self.times, self.calls = run, [], 0
        self.time(warmup)
        self.times.clear()

    def time(self, steps: int) -> None:
        for _ in range(steps):
            start = time.perf_counter()
            self.run(self.calls)
            self.times.append(time.perf_counter() - start)
            self.calls += 1

    def figures(self) -> tuple[float, float]:
        return 1e3 * statistics.median(self.times), 1e3 * float(np.percentile(self.times, P95))


def model(name: str):
    torch.manual_seed(0)
    return build_model(name).eval()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} threads, batch 1, {args.steps} steps per cell "
          f"after {args.warmup}, {args.rounds} interleaved rounds, JPEG {len(camera_jpeg())} bytes")
    paad, roar = model("paad"), model("roar")
    with torch.inference_mode():
        cells = {"PAAD bare forward": Cell(bare_forward(paad), args.warmup),
                 "ROAR bare forward": Cell(bare_forward(roar), args.warmup),
                 "PAAD detector step": Cell(detector_step(paad), args.warmup),
                 "ROAR detector step": Cell(detector_step(roar), args.warmup),
                 "pre-processing only": Cell(preprocessing_only(), args.warmup)}
        for _ in range(args.rounds):
            for cell in cells.values():
                cell.time(args.steps // args.rounds)
    print("| cell | median (ms) | p95 (ms) |\n|---|---|---|")
    for name, cell in cells.items():
        median, p95 = cell.figures()
        print(f"| {name} | {median:.1f} | {p95:.1f} |")
    ratio = cells["ROAR detector step"].figures()[0] / cells["PAAD bare forward"].figures()[0]
    print(f"ROAR detector step / PAAD bare forward (medians): {ratio:.3f} (target < 1.1)")


if __name__ == "__main__":
    main()
