# @package _global_
# The one smoke configuration: a minute-long end-to-end run on tiny episodes (tests and CI; the
# experiments' smoke scale trains with it).
torch_threads: 1
trainer:
  accelerator: cpu
  max_epochs: 1
  limit_train_batches: 2
  limit_val_batches: 2
  enable_progress_bar: false
