# No training diagnostics recording.
diagnostics:
  enabled: false
