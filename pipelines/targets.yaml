# Precision targets near jamming: say the errors, get the work. N = 256 at phi = 0.83 and
# 0.835 (phi_J - phi = 0.013 and 0.008 against the paper's N -> infinity 0.8433), sheared
# at gdot = 1e-4 (reached through 1e-3). The seeds and strain below are a pilot (2 seeds
# x 4 snapshots per point); a point whose tau_a misses 10 % or whose eta_p misses 5 % is
# extended from its own errors, first with more strain per seed, then with more seeds,
# up to 4 seeds x 16 snapshots (results/targets/points.csv `targets`, summary.json
# `targets`, figure targets_error_against_work; `jampipe plan` predicts the work).
study: targets
model: rd
grid:
  n: [256]
  phi: [0.83, 0.835]
  gdot: [1.0e-4]
seeds: 2
shear:
  ladder: [1.0e-3]
  start_strain: 1.0
  equilibrate_strain: 0.5
  strain: 1.0
  snapshot_every: 0.25
relax:
  floor: 1.0e-13
  fit_max: 1.0e-7
targets:
  tau_a: 0.10             # relative error of the mean tau_1
  eta_p: 0.05             # relative error of p / gdot
  max_seeds: 4
  max_strain: 4.0         # steady shear per seed: at most 16 snapshots
analysis:
  dz_max: 0.3
numerics: {shear_integrator: rkc, integrator: rkc}
