# Filter consistency of the EKF on the nominal flight: 20 seeds of diagrams/tilt_ekf.yaml (a
# new seed draws new IMU noise, biases and motion-capture noise). Not a scenario file: run it
#   tiltquad campaign diagrams/campaign_tilt_ekf_nees.yaml
# The NEES of the 9-dimensional navigation error [δp, δv, δθ] (results.csv column nees_mean,
# each run's time average) averaged over the 20 runs is checked against the two-sided 95 %
# chi-square interval of a 20-run average, [χ²(0.025, 180), χ²(0.975, 180)]/20 = [7.24, 10.95]
# (docs/results.md#estimation). The RTI back end for throughput.
campaign: tilt_ekf_nees
description: >-
  EKF consistency on the nominal flight flown on estimated state (diagrams/tilt_ekf.yaml), RTI
  NMPC: 20 seeds of the sensors' noise; the navigation NEES (dimension 9) per run.
scenario: tilt_ekf.yaml
set:
  tilt.nmpc.solver: rti
groups:
  - name: seeds                           # 20: IMU and motion-capture noise, biases
    seeds: {first: 0, count: 20}
