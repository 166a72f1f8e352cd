# The study the cluster tests run: four independent branches (seeds) of 1024 disks, each a
# shear of a few seconds on one core in short segments, so that a signal lands mid-stage
# and a checkpoint is never far behind; two snapshots per branch, each relaxed.
study: cluster-test
model: rd
dt: 0.2
grid:
  n: [1024]
  phi: [0.80]
  gdot: [1.0e-4]
seeds: 4
shear:
  start_strain: 0.5
  equilibrate_strain: 0.5
  strain: 1.0
  snapshot_every: 0.5
  sample_every: 0.01
relax:
  floor: 1.0e-13
  fit_max: 1.0e-7
numerics:
  segment_steps: 2000
