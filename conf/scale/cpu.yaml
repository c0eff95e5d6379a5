# python -m roar_lab.experiments NAME --scale cpu : the simulator's `cpu` preset on 2 CPU cores
# with the feature cache. Every model and 5 seeds; fewer training frames (4,800, about a sixth of
# the paper's) and epochs (12 instead of 50) than the paper, a larger test split (36,000 frames,
# about 360 episodes: the paired intervals' width is mostly the test episodes'), windows of 32 frames
# every 8 in batches of 8 (the paper: 8, non-overlapping, batches of 16; the same frames per batch
# and per epoch as 16-frame windows every 4 in batches of 16): on shorter windows ROAR's state,
# carried over whole test episodes, turned unstable (8 frames: 2 of 3 seeds) or latched on one
# long test episode (16 frames: 1 of 3 seeds; docs/training.md, "Learning diagnosis").
# Tables I and III are 45 runs; a ROAR, PAAD, IO-ROAR or Graph Fusion run takes 5-6 min with
# another beside it, CNN-LSTM and NMFNet under 1 min: at 5 seeds, from an empty folder, Table I
# took 80 min (data included) and Table III 44 min more on 2 cores (experiments/README.md).
simulator:
  preset: cpu
  seed: 0
pretrain_steps: 1200  # batches of 16: about 12.5 min at half resolution (docs/training.md)
pretrain_image_downscale: 2  # 2x2-averaged images: four times cheaper than full resolution
seeds: 5
jobs: 2  # two single-threaded training processes, one per core
train_overrides: [experiment=demo, trainer.max_epochs=12, data.num_workers=0, callbacks=none,
                  data.window_length=32, data.window_stride=8, data.batch_size=8]
bootstrap_draws: 1000  # resamples of test episodes and seeds behind each 95 % interval
resolution_target: 0.05  # the median paired half-width of Table I this scale is sized for
inference:
  warmup: 10
  steps: 50
  rounds: 5  # interleaved rounds of `steps` per model; the 95 % interval resamples them
  seed: 0
synthetic:
  max_occluded: 6
  clip_length: 8
  clips: 40
  mode: dark
  obstacle_within_m: 2.0
  alarm_recall: 0.6
