name: nmfnet
# extra constructor arguments of the model
params: {}
