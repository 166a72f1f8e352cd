# rkc-shear-validation.yaml's hardest point again with two more seeds: RD, N = 1024,
# phi = 0.838 (phi_J - phi = 0.005), gdot = 1e-7 (fss.yaml's rate and density), seeds 2
# and 3, each prepared by Heun, its steady shear (strain 0.5) run by Heun and by RKC at
# tolerances 1e-5 and 1e-6 d_s, one relaxation per shear. It decided the default
# tolerance (1e-6); pipelines/README.md has the numbers and run time.
study: rkc-shear-validation-seeds
model: rd
grid:
  n: [1024]
  phi: [0.838]
  gdot: [1.0e-7]
seeds: [2, 3]
shear:
  ladder: [1.0e-5, 1.0e-6]
  start_strain: 1.0          # at 1e-5 from the random start
  equilibrate_strain: 0.3    # at 1e-6 and 1e-7
  strain: 0.5
  snapshot_every: 0.5        # one relaxation per steady shear
  sample_every: 0.002
relax: {floor: 1.0e-13, fit_max: 1.0e-7}
numerics: {integrator: rkc}
convergence:
  shear_rkc: [1.0e-5, 1.0e-6]
