"""python -m roar_lab.review: trained models side by side on episodes, in one Rerun recording.

`__main__` parses the command line; `models` loads checkpoints and names them; `session` logs the
episodes (all or selected frames, synthetic-occlusion sweeps); `viewer` runs a loopback-only web
viewer. The logging itself is `roar_lab.viz`.
"""
