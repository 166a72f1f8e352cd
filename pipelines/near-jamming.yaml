# Relaxations close to jamming: N = 1024 at phi = 0.838 (phi_J - phi = 0.005), from the
# steady states at gdot = 1e-4 and 1e-5 (reached through 1e-3), 2 seeds x 3 snapshots.
# Here a relaxation can take 1e5 tau_0 or more to decay, and a rule based on the clock
# alone calls such a slow decay jammed: this study shows how the physical test
# (protocol/jamming.rs: a stable minimum of the rattler-free network at positive
# pressure, by force balance and the Hessian) classifies them.
# The early stop finishes a slow, unjammed relaxation once its slowest mode dominates.
study: near-jamming
model: rd
grid:
  n: [1024]
  phi: [0.838]
  gdot: [1.0e-4, 1.0e-5]
seeds: 2
shear:
  ladder: [1.0e-3, 1.0e-4]
  start_strain: 1.0
  equilibrate_strain: 0.3
  strain: 0.3
  snapshot_every: 0.1
relax:
  early_stop: true
analysis:
  dz_max: 0.3
