name: cnn_lstm
# extra constructor arguments of the model
params: {}
