# The paper's finite-size study: phi = 0.838, gdot = 1e-7, N = 1024, 4096, 65536, RD;
# 40 relaxations per seed (one per 0.25 of strain over a steady shear of 10), reached
# through the steady states at 1e-5 and 1e-6. Every shear stage by error-controlled RKC
# (each disk's error per step at most 1e-2 of the contacts' RMS overlap, validated in
# rkc-shear-norm*.yaml) and every relaxation by RKC on the schedule at max_step 1: at
# this density (N = 1024) the default 5 ends 9 of 24 relaxations in another network than
# Heun's and 1 keeps all but 2 (rkc-relax-near-jamming.yaml, rkc-relax-steps.yaml).
# Cluster-sized: `jampipe plan` prices it at about 970 core-hours on an empty store
# (docs/cluster.md, "What fss.yaml costs"); nobody is expected to finish it on a laptop.
study: fss
model: rd
grid:
  n: [1024, 4096, 65536]
  phi: [0.838]
  gdot: [1.0e-7]
seeds: 4
shear:
  ladder: [1.0e-5, 1.0e-6]
  start_strain: 1.0          # at 1e-5 from the random start
  equilibrate_strain: 0.5    # at 1e-6 and at 1e-7
  strain: 10.0
  snapshot_every: 0.25
  sample_every: 0.01
# tau_1 reaches 1e5-5e5 at N = 65536 here (the paper's Fig. 3), and a relaxation from
# p ~ 1e-4 to the floor takes about 20 tau_1: up to 1e7 tau_0 (1e7 RKC steps of 1).
# Those still above the floor at 1e6 are continued (to 1e7, then 1e8): the same results
# as one long limit, without pricing every relaxation at it.
relax: {floor: 1.0e-13, fit_max: 1.0e-7, time_limit: 1.0e6, extend_to: 1.0e8}
numerics: {shear_integrator: rkc, shear_tolerance: 1.0e-2, integrator: rkc, max_step: 1}
analysis: {phi_j: 0.8433, dz_max: 0.08}
