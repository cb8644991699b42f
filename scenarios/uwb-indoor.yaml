# uwb-indoor — ten small UAVs with UWB two-way-ranging radios in a 30 m hall with two pillars.
# Time-of-flight ranging (sensing.ranging.law: additive): σ = 0.1 m on LOS links, 0.3 m
# through a pillar (NLOS), and on any link, one reading in ten long by a positive excess of
# 0.5 m on average (reflections; noise: excess), each radio's antenna delay calibrated
# beforehand (offsets_m, ±0.1 m; a pair's bias is the sum).
# The swarm launches from a 1 m grid beside the user and spreads to a 3 m grid; 0.5 m/s at
# 10 Hz, 0.3 m safety distance, 1 m from the pillars. Every key is written out.
version: 1
name: uwb-indoor
dimension: 2
user: [0, 0]
uavs:
  start: {shape: grid, spacing: 1, count: 10, columns: 5}   # the first listed at (1, 0)
  target: {shape: grid, spacing: 3, columns: 5}
  reference: auto
obstacles:
  - {min: [7.2, 1.2], max: [7.8, 1.8]}              # a pillar inside the target grid: NLOS links
  - {min: [10.2, -2.5], max: [10.8, -1.5]}
sensing:
  model: ranging
  ranging:
    law: additive
    sigma_m: 0.1
    sigma_per_m: 0
    nlos_sigma_m: 0.3
    noise: excess
    excess_probability: 0.1
    excess_mean_m: 0.5
    offsets_m: {0: 0.05, 1: -0.1, 2: 0.1, 3: -0.05, 4: 0.08, 5: -0.1, 6: 0.02, 7: 0.1, 8: -0.08, 9: 0.06, 10: -0.03}
  bearing: {sigma_deg: 10}
  xi: 1
  max_range_m: 30
control: {speed: 0.5, dt: 0.1, safety_distance: 0.3, obstacle_distance: 1.0, policy: guarded, actuation_noise_m: 0.02}
simulation: {steps: 600, trials: 20, seed: 1, estimator: ekf}
