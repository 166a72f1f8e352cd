# A work-precision study: the same sheared states relaxed, and the same equilibrated
# states sheared, at dt = 0.4, 0.2 (the paper's), 0.1, 0.05 and 0.025, for RD and CD at
# N = 256 and 1024, phi = 0.80 and 0.83. results/work-precision/work_precision.csv gives,
# per point, quantity and dt, the value, the Richardson extrapolation to dt -> 0, the
# difference from it, the observed order and the cost, and whether dt's bias lies within
# the statistical error of the point's mean; convergence.csv has every run. A step at
# which a run is unstable (CD at 0.4) is reported as such. Each RD snapshot is also
# relaxed by RKC with step bounds 5 and 10 tau_0, against the same limit. See
# pipelines/README.md for the measured table and run time.
study: work-precision
model: [rd, cd]
grid:
  n: [256, 1024]
  phi: [0.80, 0.83]
  gdot: [1.0e-4]
seeds: 1
shear:
  ladder: [1.0e-3]
  start_strain: 1.0
  equilibrate_strain: 0.5
  strain: 1.0
  snapshot_every: 0.5
  sample_every: 0.01
relax: {floor: 1.0e-12, fit_max: 1.0e-7}
convergence:
  dt: [0.4, 0.2, 0.1, 0.05, 0.025]
  rkc: [5, 10]
