# Error-controlled RKC shear against Heun's at two N (issue 43): RD, N = 1024 and 4096,
# phi = 0.838, gdot = 1e-6, four independent seeds. Each seed's branch is prepared by Heun
# (strain 0.5 at 1e-5 from a random start, then 0.2 at 1e-6); from that one state its
# steady shear (strain 0.3) is run by Heun, the reference, and again by RKC at each
# tolerance (a fraction of the overlap scale sqrt(E/N), see docs/methods.md, "RKC
# shear"). results/rkc-shear-norm/work_precision.csv compares each tolerance's means with
# Heun's: `seed_deviation` is the mean over seeds of the paired difference (RKC minus
# Heun, same start) over its standard error from the seeds' scatter, which does not lean
# on one run's blocking error. The norm must not thin out with N: the deviations at N =
# 4096 must be no larger than at 1024. No relaxations: the shear alone is compared.
study: rkc-shear-norm
model: rd
grid:
  n: [1024, 4096]
  phi: [0.838]
  gdot: [1.0e-6]
seeds: 4
shear:
  ladder: [1.0e-5]
  start_strain: 0.5          # at 1e-5 from the random start
  equilibrate_strain: 0.2    # at 1e-6
  strain: 0.3
  snapshot_every: 0.3        # one steady shear per seed, no relaxations
  sample_every: 0.002
convergence:
  shear_rkc: [1.0e-3, 1.0e-2, 3.0e-2]
