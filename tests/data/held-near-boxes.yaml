# held-near-boxes — a held formation of 12 UAVs spread over ~60 m with two small boxes, each
# a couple of metres from a UAV's corner-side position; d_O = 1 m, ranging with σ_sh = 4 dB
# and α = 2.5. The targets are the start positions (UAV 1 on +x: the relative frame is the
# world frame), so every UAV is asked to hold where it launched.
version: 1
name: held-near-boxes
dimension: 2
user: [0, 0]
uavs:
  start: [[10, 0], [20, 10], [-10, 15], [-25, -5], [5, -20], [28, -12], [-18, 25], [15, 27],
                [-28, 20], [0, 30], [-15, -25], [25, 25]]
  target: [[10, 0], [20, 10], [-10, 15], [-25, -5], [5, -20], [28, -12], [-18, 25], [15, 27],
           [-28, 20], [0, 30], [-15, -25], [25, 25]]
obstacles:
  - {min: [17.5, 6.5], max: [19, 8]}
  - {min: [6.5, -18.5], max: [8, -17]}
sensing:
  model: ranging
  ranging: {sigma_sh_db: 4, path_loss_exponent: 2.5, nlos_bias_db: 3, noise: gaussian}
control: {speed: 1.0, dt: 0.1, safety_distance: 0.5, obstacle_distance: 1.0, policy: guarded, actuation_noise_m: 0.05}
simulation: {steps: 3000, trials: 20, seed: 1, estimator: ekf}
