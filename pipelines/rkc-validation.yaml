# RKC against Heun: every sheared snapshot is relaxed by Heun at dt = 0.2 (the paper's),
# 0.1 and 0.05 (whose Richardson extrapolation is the reference) and by RKC with step
# bounds of 5, 10, 20 and 50 tau_0, RD at N = 256 and 1024, phi = 0.80 and 0.83
# (3 seeds x 4 snapshots = 12 relaxations per point, 48 in all). work_precision.csv has,
# per point and method, the median error of tau_1, tau_spec, z_1 and rattlers against
# the reference, how many relaxations ended in another network than Heun's at 0.05, and
# the force evaluations spent; figures/work_precision_relax draws error against work.
# See pipelines/README.md for the measured table and run time.
study: rkc-validation
model: [rd]
grid:
  n: [256, 1024]
  phi: [0.80, 0.83]
  gdot: [1.0e-4]
seeds: 3
shear:
  ladder: [1.0e-3]
  start_strain: 1.0
  equilibrate_strain: 0.5
  strain: 2.0
  snapshot_every: 0.5
  sample_every: 0.01
relax: {floor: 1.0e-12, fit_max: 1.0e-7}
convergence:
  dt: [0.2, 0.1, 0.05]
  shear: false
  rkc: [5, 10, 20, 50]
