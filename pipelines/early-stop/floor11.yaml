# Validation of the early stop (README, "Relaxations"): 32 relaxations of 256 disks at
# four densities, from shared sheared states; this file: run to p < 1e-11 (above the positions' round-off, see README).
# Compare relaxations.csv of early.yaml with full.yaml and floor12.yaml row by row.
study: early-stop-floor11
grid: {n: [256], phi: [0.80, 0.81, 0.82, 0.83], gdot: [1.0e-4]}
seeds: 2
shear: {ladder: [1.0e-3], start_strain: 1.0, equilibrate_strain: 0.5, strain: 2.0, snapshot_every: 0.5}
relax: {floor: 1.0e-11}
