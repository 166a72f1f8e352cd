# RKC shear against Heun's (issue 23): RD, N = 1024, phi = 0.83 and 0.838, gdot = 1e-5,
# 1e-6 and 1e-7. Each branch is prepared by Heun (the ladder 1e-5 -> 1e-6 -> 1e-7), its
# steady shear is run by Heun (the reference) and again by error-controlled RKC at
# tolerances 1e-5 and 1e-6 d_s from the same equilibrated state, and every snapshot of
# each is relaxed (by RKC relaxations, max_step 5, validated in rkc-validation.yaml).
# results/rkc-shear-validation/work_precision.csv: per point and quantity, each RKC
# shear's means against Heun's, in combined standard errors (deviation), with the force
# evaluations; tau_a and z1_a rows for the relaxations. pipelines/README.md has the
# measured table and run time; rkc-shear-validation-4096.yaml is the same at N = 4096.
study: rkc-shear-validation
model: rd
grid:
  n: [1024]
  phi: [0.83, 0.838]
  gdot: [1.0e-5, 1.0e-6, 1.0e-7]
seeds: 1
shear:
  ladder: [1.0e-5, 1.0e-6]
  start_strain: 1.0          # at 1e-5 from the random start
  equilibrate_strain: 0.3    # at 1e-6 and 1e-7
  strain: 0.5
  snapshot_every: 0.1        # 5 relaxations per steady shear
  sample_every: 0.002
relax: {floor: 1.0e-13, fit_max: 1.0e-7}
numerics: {integrator: rkc}
convergence:
  shear_rkc: [1.0e-5, 1.0e-6]
