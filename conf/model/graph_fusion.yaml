name: graph_fusion
# extra constructor arguments of the model
params: {}
