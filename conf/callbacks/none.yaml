# Checkpoints only: no diagnostics recording.
diagnostics:
  enabled: false
