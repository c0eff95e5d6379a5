# Paper Table III: the state query is the automatic occlusion labels repeated to the query width.
name: fixed_occlusion
