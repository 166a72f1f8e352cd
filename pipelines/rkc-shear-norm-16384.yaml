# rkc-shear-norm.yaml at N = 16384 (issue 43: the norm must not thin out with N): RD,
# phi = 0.838, gdot = 1e-6, four seeds, each prepared by Heun (strain 0.3 at 1e-5 from a
# random start, then 0.1 at 1e-6), its steady shear (strain 0.1: the larger system
# averages over 16 times the disks of N = 1024) run by Heun and by RKC at each tolerance
# from the same state.
study: rkc-shear-norm-16384
model: rd
grid:
  n: [16384]
  phi: [0.838]
  gdot: [1.0e-6]
seeds: 4
shear:
  ladder: [1.0e-5]
  start_strain: 0.3          # at 1e-5 from the random start
  equilibrate_strain: 0.1    # at 1e-6
  strain: 0.1
  snapshot_every: 0.1        # one steady shear per seed, no relaxations
  sample_every: 0.001
convergence:
  shear_rkc: [1.0e-2, 3.0e-2]
