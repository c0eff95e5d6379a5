# @package _global_
# A minute-long end-to-end run on the `tiny` preset (tests and CI).
torch_threads: 1
trainer:
  accelerator: cpu
  max_epochs: 1
  limit_train_batches: 2
  enable_progress_bar: false
