# python -m roar_lab.experiments NAME --scale cpu : the simulator's `cpu` preset on 2 CPU cores
# with the feature cache. Every model and 5 seeds; fewer frames (4,800 training, 2,400 test, about
# a sixth of the paper's) and epochs (12 instead of 50, on overlapping windows) than the paper.
# Tables I and III are 45 runs; on the simulator's version 2 a ROAR-sized run of 12 epochs takes
# 8-10 min on one core and a PAAD run 11, so both tables need about 3.3 h on 2 cores
# (experiments/README.md).
simulator:
  preset: cpu
  seed: 0
pretrain_steps: 1200  # batches of 16: about 12.5 min at half resolution (docs/training.md)
pretrain_image_downscale: 2  # 2x2-averaged images: four times cheaper than full resolution
seeds: 5
jobs: 2  # two single-threaded training processes, one per core
train_overrides: [experiment=demo, trainer.max_epochs=12, data.num_workers=0, callbacks=none]
bootstrap_draws: 1000  # resamples of test episodes and seeds behind each 95 % interval
inference:
  warmup: 10
  steps: 50
synthetic:
  max_occluded: 6
  clip_length: 8
  clips: 40
  mode: dark
  obstacle_within_m: 2.0
  alarm_recall: 0.6
