name: paad
# extra constructor arguments of the model
params: {}
