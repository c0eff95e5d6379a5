# The complete model.
name: none
