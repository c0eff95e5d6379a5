# Stop after 5 epochs without a better val/pr_auc.
early_stopping:
  patience: 5
