# The scenario of the log reader's fuzz seeds (scripts/fuzz-log.sh, fuzz/log_fuzz.cpp): four
# UAVs, hybrid sensing with an RSS calibration, one obstacle, a short run.
name: hybrid-4
uavs:
  start: [[2, 0], [2, -2], [2, 2], [4, 0]]
  target: {shape: circle, radius: 10}
obstacles:
  - {min: [20, -3], max: [24, 3]}
sensing:
  model: hybrid
  ranging: {reference_power_dbm: -40}
simulation: {steps: 4, trials: 1, estimator: ekf}
