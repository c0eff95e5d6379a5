name: adam
lr: 0.0005  # paper
weight_decay: 0.00015  # paper
