# The main job: the paper's story in about a minute on 2 cores. 256 disks at three
# densities below jamming, sheared at gdot = 1e-4 (reached through 1e-3), three seeds,
# twelve snapshots per seed and a relaxation from each (108 relaxations). It fits beta
# (tau against phi_J - phi) and beta/u_z (tau_1 against delta z_1), draws the figures and
# prints those numbers beside the paper's with both regimes: the paper's are N = 65536
# and phi_J - phi < 0.006, so the numbers differ and are not meant to agree.
# Shear and relaxations step by RKC: by Heun this grid with 2 seeds and a shorter shear
# (strain 2) took 133 s, by RKC with strain 3 35 s.
study: quick
model: rd
grid:
  n: [256]
  phi: [0.81, 0.82, 0.83]
  gdot: [1.0e-4]
seeds: 3
shear:
  ladder: [1.0e-3]          # 1e-4 starts from the 1e-3 state after start_strain
  start_strain: 1.0         # from the random start
  equilibrate_strain: 0.5   # at 1e-4, before the snapshots
  strain: 3.0               # steady shear per seed: long enough to measure its decorrelation
  snapshot_every: 0.25      # 12 snapshots per seed, farther apart than that decorrelation
relax:
  floor: 1.0e-13            # run until p < floor (the paper's protocol)
  fit_max: 1.0e-7           # tau_1 from ln p over 10 floor < p < fit_max
analysis:
  phi_j: 0.8433             # the paper's N -> infinity value, imposed in the beta fit
  dz_max: 0.3               # these states relax from farther below isostatic than the paper's
numerics: {shear_integrator: rkc, integrator: rkc}
