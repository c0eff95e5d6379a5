# python -m roar_lab.experiments NAME --scale cpu : the `demo` preset on 2 CPU cores with the
# feature cache. Every model and 5 seeds; fewer frames (2,400 training, 1,200 test) and epochs (20)
# than the paper.
simulator:
  preset: demo
  seed: 0
pretrain_steps: 40
seeds: 5
jobs: 2  # two single-threaded training processes, one per core
train_overrides: [experiment=demo, data.num_workers=0, callbacks=none]
inference:
  warmup: 10
  steps: 50
synthetic:
  max_occluded: 6
  clip_length: 8
  clips: 40
  mode: dark
