"""Table II: parameters and batch-1 network inference time of every model on this machine's device.

Inference time is the median over `scale.inference.steps` calls of `model.step` (after `warmup`
calls), in inference mode with the recurrent state fed back, image input (the frozen ResNet-18
trunk included), eager PyTorch; CUDA when a GPU is visible (synchronised), else the CPU.
`experiments/benchmarks/bench_models.py` measures more variants (channels_last, compile, cache).
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import torch

from roar_lab.experiments.machine import device_name
from roar_lab.experiments.names import MODEL_NAMES, MODEL_ORDER
from roar_lab.experiments.report import Table, write_tables
from roar_lab.experiments.workspace import Workspace
from roar_lab.models import StepInputs, build_model, count_parameters

PAPER = {"graph_fusion": (5.98, 11.98), "paad": (4.99, 11.91), "roar": (4.99, 11.92)}  # paper Table II


def example_inputs(horizon: int, device: str, generator: torch.Generator) -> StepInputs:
    values = dict(camera=torch.randn(1, 3, 240, 320, generator=generator),
                  path_image=torch.rand(1, 1, 240, 320, generator=generator),
                  lidar=torch.rand(1, 1081, generator=generator),
                  planned_path=torch.randn(1, horizon, 2, generator=generator),
                  occlusion_labels=torch.zeros(1, 2))
    return StepInputs(**{name: value.to(device) for name, value in values.items()})


@torch.inference_mode()
def step_latency_ms(model, device: str, warmup: int, steps: int) -> float:
    """Median batch-1 `model.step` time in milliseconds."""
    inputs = example_inputs(model.horizon, device, torch.Generator().manual_seed(0))
    times = []
    for index in range(warmup + steps):
        start = time.perf_counter()
        outputs = model.step(inputs)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        if index >= warmup:
            times.append(time.perf_counter() - start)
        inputs.state = outputs.next_state
    return 1000 * statistics.median(times)


def run(workspace: Workspace) -> list[Path]:
    device = "cuda" if torch.cuda.is_available() else "cpu"
    settings = workspace.scale.inference
    table = Table(f"Table II: network inference time (batch 1) and parameters on {device_name(device)}",
                  ["Model", "Inference time (ms)", "Parameters (million)",
                   "Paper time (ms, RTX 2070 Super)", "Paper parameters (million)"], digits=2)
    for name in MODEL_ORDER:
        torch.manual_seed(0)
        model = build_model(name).eval().to(device)
        paper_ms, paper_params = PAPER.get(name, (float("nan"), float("nan")))
        table.add(MODEL_NAMES[name], step_latency_ms(model, device, settings.warmup, settings.steps),
                  count_parameters(model) / 1e6, paper_ms, paper_params)
    table.notes.append(f"Median of {settings.steps} steps after {settings.warmup} warm-up steps, "
                       f"eager PyTorch, image input (trunk included); n/a: not in the paper.")
    return write_tables(workspace.root, "table2", [table], header=workspace.header("Table II"))
