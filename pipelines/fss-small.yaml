# The finite-size study of fss.yaml scaled to about 30 minutes on 2 cores: N = 128 to
# 1024 instead of 1024 to 65536, gdot = 1e-5 instead of 1e-7, and three densities
# (0.81 to 0.83) instead of 0.838 alone: small systems at 0.838 jam in about half of their
# relaxations (measured: 12 of 24 at N = 128 to 512), and the three densities also give
# the beta fits. 2 seeds x 12 relaxations per point. delta z_1 < 0.3 for the tau_1 fits,
# since these states relax from farther below isostatic than the paper's. Every figure of
# the analysis is drawn; see README.md for the measured run time and results.
study: fss-small
model: rd
grid:
  n: [128, 256, 512, 1024]
  phi: [0.81, 0.82, 0.83]
  gdot: [1.0e-5]
seeds: 2
shear:
  ladder: [1.0e-3, 1.0e-4]
  start_strain: 1.0
  equilibrate_strain: 0.5
  strain: 3.0
  snapshot_every: 0.25
  sample_every: 0.01
relax: {floor: 1.0e-13, fit_max: 1.0e-7}
analysis: {phi_j: 0.8433, dz_max: 0.3}
