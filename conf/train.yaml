# python -m roar_lab.train [group=option ...] [key=value ...]   (-m for sweeps)
defaults:
  - model: roar
  - ablation: none
  - data: default
  - trainer: default
  - optimizer: adam
  - callbacks: default
  - _self_
  - experiment: null

seed: 0
# CPU threads for torch in the training process (null: torch's default, one per core). With data
# loader workers on a 2-core machine, 1 avoids oversubscribing the cores (much faster).
torch_threads: null
horizon: 10  # paper: T = 10 future steps
# Pretrained camera trunk (torchvision ResNet-18 or visual-navigation checkpoint); null = random
# initialisation (see docs/training.md, "Camera trunk").
camera_trunk: null
loss:
  alpha: 6.21  # paper Sec. III-C
  beta: 0.621  # paper: 0.1 alpha
  gamma: 0.621  # paper: 0.1 alpha
evaluate:
  test: true  # score the test split with the best checkpoint when training ends
  reset_state: false

hydra:
  run:
    dir: runs/${now:%Y-%m-%d_%H-%M-%S}_${model.name}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${model.name}_${ablation.name}_seed${seed}
  job:
    chdir: false
