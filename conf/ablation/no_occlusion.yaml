# Paper Table III: no occlusion heads; the state query is the state (Q = K = V). ROAR and IO-ROAR only.
name: no_occlusion
