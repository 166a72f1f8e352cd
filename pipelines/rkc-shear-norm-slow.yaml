# rkc-shear-norm.yaml at the slower rate, N = 1024 only: gdot = 1e-7, phi = 0.838, four
# seeds, each prepared by Heun (0.5 at 1e-5, 0.1 at 1e-6, 0.1 at 1e-7), its steady shear
# (strain 0.2) run by Heun and by RKC at each tolerance from the same state.
study: rkc-shear-norm-slow
model: rd
grid:
  n: [1024]
  phi: [0.838]
  gdot: [1.0e-7]
seeds: 4
shear:
  ladder: [1.0e-5, 1.0e-6]
  start_strain: 0.5          # at 1e-5 from the random start
  equilibrate_strain: 0.1    # at 1e-6 and at 1e-7
  strain: 0.2
  snapshot_every: 0.2
  sample_every: 0.001
convergence:
  shear_rkc: [1.0e-2, 3.0e-2]
