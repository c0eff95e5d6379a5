# The learning rate times gamma every step_size epochs.
name: step
step_size: 10
gamma: 0.5
