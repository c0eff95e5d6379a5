# The Trainer as TrainerSettings (roar_lab/configs.py) defines it: 50 epochs (reference), fp32,
# CUDA when there is one.
