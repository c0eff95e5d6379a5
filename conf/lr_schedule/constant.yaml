# A constant learning rate (the paper).
name: constant
