name: io_roar
# extra constructor arguments of the model
params: {}
