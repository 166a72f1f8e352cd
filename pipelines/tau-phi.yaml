# tau, tau_diss and eta_p against phi at two shear rates, with the beta fits of
# summary.json (tau_against_phi_j_minus_phi) and tau / eta_p per point in points.csv.
# 256 disks, four densities, two seeds, four relaxations per seed and point. See
# README.md for the measured run time.
study: tau-phi
model: rd
grid:
  n: [256]
  phi: [0.80, 0.81, 0.82, 0.83]
  gdot: [1.0e-3, 1.0e-4]
seeds: 2
shear:
  ladder: [1.0e-3]
  start_strain: 1.0
  equilibrate_strain: 0.5
  strain: 2.0
  snapshot_every: 0.5
relax: {floor: 1.0e-13, fit_max: 1.0e-7}
analysis: {phi_j: 0.8433}
