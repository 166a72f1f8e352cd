# The N = 1024 half of pipelines/paper-4096.yaml (its stages, the same keys), analysed
# alone while the N = 4096 half runs: `jampipe run` of this file on the study's store
# computes only its fit.
# The paper's regime on one machine (issue 41): RD, N = 4096 (and N = 1024 beside it for
# the finite-size spread) at phi = 0.836, 0.838 and 0.840 (phi_J - phi = 0.007-0.003
# against the paper's N -> infinity 0.8433), sheared at gdot = 1e-6 (reached through the
# steady states at 1e-4 and 1e-5), 3 seeds x 5 snapshots per point: 45 relaxations per N.
# Near phi_J at N = 4096 a relaxation has tau_1 of 1e4-1e6 and takes about 20 tau_1 to
# reach the floor, so relaxations still decaying at 1e6 tau_0 are continued (to 1e7,
# then 3e7). Every shear by error-controlled RKC, every relaxation by RKC (both the
# defaults validated in docs/validation.md). docs/validation.md "The paper's regime"
# reports what it measured and what it cost; docs/results/paper-4096/ holds its tables,
# figures and digests, which `jampipe verify` checks.
study: paper-4096-n1024
model: rd
grid:
  n: [1024]
  phi: [0.836, 0.838, 0.840]
  gdot: [1.0e-6]
  # and at one density a ten times slower rate (through the steady state at 1e-6), with
  # 2 seeds x 3 snapshots: its shear costs ten times as much per strain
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
