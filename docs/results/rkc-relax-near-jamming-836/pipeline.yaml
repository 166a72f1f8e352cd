# RKC relaxations against Heun's near phi_J, by statistics (issue 43): RD, N = 1024,
# phi = 0.836 and 0.838, snapshots of a steady shear at gdot = 1e-5 (RKC shear at the
# default tolerance), 6 seeds x 4 snapshots = 24 relaxations per point. Every snapshot is
# relaxed by Heun at dt = 0.2 (the study's own, the paper's protocol) and by RKC on its
# time schedule (max_step 5, the default). Near phi_J a relaxation that passes a saddle
# ends in a network that any perturbation may change, so the comparison is of
# distributions: results/rkc-relax-near-jamming/work_precision.csv (per point: tau_a,
# z1_a, the median tau_1 ratio, the networks changed, a two-sample test of delta z_1).
study: rkc-relax-near-jamming-836
model: rd
grid:
  n: [1024]
  phi: [0.836]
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
  rkc: [5]
  rkc_tolerance: [3.0e-1, 1.0]
