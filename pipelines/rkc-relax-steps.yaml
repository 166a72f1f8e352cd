# How RKC relaxations on the time schedule converge to Heun's near phi_J as the step
# bound shrinks (issue 43): RD, N = 1024, phi = 0.838, the 24 snapshots of
# rkc-relax-near-jamming.yaml at that density (6 seeds x 4, a steady shear at gdot =
# 1e-5), each relaxed by Heun at dt = 0.2 and by RKC on the schedule at max_step 5 (the
# default), 2 and 1. Every key but the last two bounds' is rkc-relax-near-jamming.yaml's,
# so on its store only those are computed. Results: convergence.csv (per relaxation),
# work_precision.csv and relax_statistics.csv (per bound: tau_a, the median tau_1 ratio,
# the networks changed, a two-sample test of delta z_1); docs/validation.md, "RKC
# relaxations near phi_J, by statistics".
study: rkc-relax-steps
model: rd
grid:
  n: [1024]
  phi: [0.838]
  gdot: [1.0e-5]
seeds: 6
shear:
  ladder: [1.0e-4]
  start_strain: 0.5          # at 1e-4 from the random start
  equilibrate_strain: 0.2    # at 1e-5
  strain: 0.3
  snapshot_every: 0.075      # 4 snapshots per seed
numerics: {shear_integrator: rkc}
relax: {}
convergence:
  shear: false
  rkc: [5, 2, 1]
