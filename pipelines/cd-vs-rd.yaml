# The same points for both models: tau_1 against delta z_1 for RD and CD
# (summary.json, tau1_against_dz1, one entry per model). CD starts from RD's state at
# gdot = 1e-3 and equilibrates in CD. 256 disks; see README.md for the run time.
study: cd-vs-rd
model: [rd, cd]
mass: 1.0
grid:
  n: [256]
  phi: [0.81, 0.82, 0.83]
  gdot: [1.0e-4]
seeds: 2
shear:
  ladder: [1.0e-3]
  start_strain: 1.0
  equilibrate_strain: 0.5
  strain: 2.0
  snapshot_every: 0.5
relax: {floor: 1.0e-13, fit_max: 1.0e-7}
analysis: {dz_max: 0.3}
