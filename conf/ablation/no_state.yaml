# Paper Table III: the latent state is always zero. ROAR and IO-ROAR only.
name: no_state
