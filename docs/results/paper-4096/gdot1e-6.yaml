# pipelines/paper-4096.yaml cut to gdot = 1e-6 (both sizes, without the extra point at
# 1e-7): the same stage keys, so `jampipe run` of this file on the study's store computes
# only its analyses and fit. docs/validation.md's table of beta/u_z at gdot = 1e-6.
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
