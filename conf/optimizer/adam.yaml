# Adam with the paper's learning rate and weight decay (OptimizerSettings defaults).
name: adam
