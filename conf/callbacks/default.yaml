# Training callbacks beyond checkpointing and early stopping (callbacks=none turns them off).
diagnostics:  # Rerun recording of a few validation episodes per validation epoch (docs/review_and_detect.md)
  enabled: true
  episodes: 2  # validation episodes shown, those ending in a failure first
  names: []  # or these validation episodes (file stems, e.g. [log3_001]); overrides `episodes`
  max_frames: 300  # frames logged per episode, its last ones; the model runs from the episode's start
  file_name: diagnostics.rrd  # in the run folder
