name: roar
# extra constructor arguments of the model
params: {}
