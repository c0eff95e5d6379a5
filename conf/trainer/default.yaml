max_epochs: 50  # reference (PAAD)
max_steps: null
accelerator: auto
precision: "32"
gradient_clip_val: null
check_val_every_n_epoch: 1
log_every_n_steps: 20
limit_train_batches: null
limit_val_batches: null
early_stopping_patience: null  # epochs without val/pr_auc improvement; null = off
resume: false
enable_progress_bar: true
