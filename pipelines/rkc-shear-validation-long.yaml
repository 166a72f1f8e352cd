# rkc-shear-validation.yaml at gdot = 1e-6 with four times the steady-shear strain
# (2.0 instead of 0.5; its first five snapshots are the shorter study's, shared by key):
# whether RKC's means at tolerance 1e-6 and 1e-5 stay within the statistical error of
# Heun's as the error shrinks. pipelines/README.md has the measured table and run time.
study: rkc-shear-validation-long
model: rd
grid:
  n: [1024]
  phi: [0.83, 0.838]
  gdot: [1.0e-6]
seeds: 1
shear:
  ladder: [1.0e-5]
  start_strain: 1.0          # at 1e-5 from the random start
  equilibrate_strain: 0.3    # at 1e-6
  strain: 2.0
  snapshot_every: 0.1        # 20 relaxations per steady shear
  sample_every: 0.002
relax: {floor: 1.0e-13, fit_max: 1.0e-7}
numerics: {integrator: rkc}
convergence:
  shear_rkc: [1.0e-5, 1.0e-6]
