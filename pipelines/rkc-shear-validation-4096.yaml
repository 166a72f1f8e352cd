# rkc-shear-validation.yaml at N = 4096, at the two faster rates (gdot = 1e-5 and 1e-6):
# Heun's steady shear against error-controlled RKC at tolerances 1e-5 and 1e-6 d_s from
# the same equilibrated state, each snapshot relaxed (RKC relaxations, max_step 5).
# pipelines/README.md has the measured table and run time.
study: rkc-shear-validation-4096
model: rd
grid:
  n: [4096]
  phi: [0.83, 0.838]
  gdot: [1.0e-5, 1.0e-6]
seeds: 1
shear:
  ladder: [1.0e-5]
  start_strain: 1.0          # at 1e-5 from the random start
  equilibrate_strain: 0.3    # at 1e-6
  strain: 0.5
  snapshot_every: 0.25       # 2 relaxations per steady shear
  sample_every: 0.002
relax: {floor: 1.0e-13, fit_max: 1.0e-7}
numerics: {integrator: rkc}
convergence:
  shear_rkc: [1.0e-5, 1.0e-6]
