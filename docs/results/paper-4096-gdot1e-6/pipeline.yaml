# The gdot = 1e-6 part of pipelines/paper-4096.yaml (its stages, the same keys: N = 1024
# and 4096 at phi = 0.836, 0.838 and 0.840, 3 seeds x 5 snapshots), analysed alone while
# the gdot = 1e-7 point runs: `jampipe run` of this file on the study's store computes
# only its analyses and fit, and `jampipe verify` of this file with the digests beside it
# recomputes any of its stages.
study: paper-4096-gdot1e-6
model: rd
grid:
  n: [1024, 4096]
  phi: [0.836, 0.838, 0.840]
  gdot: [1.0e-6]
seeds: 3
shear:
  ladder: [1.0e-4, 1.0e-5, 1.0e-6]
  start_strain: 0.5          # at 1e-4 from the random start
  equilibrate_strain: 0.3    # at each lower rate
  strain: 1.0
  snapshot_every: 0.2
relax: {floor: 1.0e-13, fit_max: 1.0e-7, time_limit: 1.0e6, extend_to: 3.0e7}
numerics: {shear_integrator: rkc, integrator: rkc}
analysis: {phi_j: 0.8433, dz_max: 0.08}
