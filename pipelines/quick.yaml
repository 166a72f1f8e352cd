# A small study through every stage that exists: 256 disks at two densities and two shear
# rates, two seeds each, four snapshots per steady shear and a relaxation from each.
# The lower rate starts from the steady state of the higher one (a one-rung ladder), so
# only a short strain is discarded there. See README.md for the measured run time.
study: quick
model: rd
dt: 0.2
grid:
  n: [256]
  phi: [0.78, 0.80]
  gdot: [1.0e-3, 1.0e-4]
seeds: 2
shear:
  ladder: [1.0e-3]          # 1e-4 starts from the 1e-3 state after start_strain
  start_strain: 1.0         # from the random start
  equilibrate_strain: 0.5   # at every later rate
  strain: 2.0               # steady shear, sampled every sample_every
  snapshot_every: 0.5       # 4 snapshots per branch
  sample_every: 0.01
relax:
  floor: 1.0e-13            # run until p < floor (the paper's protocol)
  fit_max: 1.0e-7           # tau_1 from ln p over 10 floor < p < fit_max
