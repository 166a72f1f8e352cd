# CD against RD where CD relaxations keep a rigid core: tau_1 against delta z_1 for both
# models (summary.json: cd_over_rd_at_equal_dz1, the paper's comparison at equal delta
# z_1; figure cd_against_rd_at_equal_dz1). At N = 256 and phi <= 0.835, or N = 1024 and
# phi <= 0.835, CD's relaxed states lost their rigid core (cd-vs-rd.yaml: 3 of 24 kept
# one); at N = 1024, phi = 0.838 one CD relaxation took 229 s on one core to p = 1e-13
# and kept 778 of 1024 disks. See pipelines/README.md for the run time.
study: cd-vs-rd-dense
model: [rd, cd]
mass: 1.0
grid:
  n: [1024]
  phi: [0.838, 0.840]
  gdot: [1.0e-4]
seeds: 2
shear:
  ladder: [1.0e-3]
  start_strain: 1.0
  equilibrate_strain: 0.5
  strain: 1.5
  snapshot_every: 0.5
relax: {floor: 1.0e-13, fit_max: 1.0e-7}
analysis: {dz_max: 0.3}
