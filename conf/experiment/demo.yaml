# @package _global_
# The README's demo on the simulator's `demo` preset, sized for 2 CPU cores (python -m roar_lab.demo).
data:
  window_stride: 2  # overlapping windows: more training samples from a small preset
  num_workers: 0
torch_threads: 1  # the demo and the cpu scale train two runs side by side, one per core
trainer:
  accelerator: cpu
  max_epochs: 20
  enable_progress_bar: false
