# A minute-long run for tests and CI.
defaults:
  - default
accelerator: cpu
max_epochs: 1
limit_train_batches: 2
limit_val_batches: 2
enable_progress_bar: false
