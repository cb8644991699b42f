# paper-formation-los — the paper's formation-control experiment in LOS.
# 9 UAVs start on a 3×3 grid with 2 m spacing next to the user (origin) and fly to a
# circle of radius 45 m around it, UAV i at angle 2π(i−1)/9 (UAV 1 at (45, 0)).
# σ_sh = 3.4 dB, α = 2, σ_b = 3 dB, σ0_b = 10°, ξ = 1, d_S = 0.5 m, d_O = 5 m,
# v = 1 m/s, Δt = 0.1 s, K = 1200 steps, N_MC = 100, seed 1. No obstacles.
# Every key is written out; none relies on a default.
version: 1
name: paper-formation-los
dimension: 2
user: [0, 0]
uavs:
  start:                                           # UAV 1 first: the frame reference
    - [2, 0]
    - [2, -2]
    - [2, 2]
    - [4, 0]
    - [4, -2]
    - [4, 2]
    - [6, 0]
    - [6, -2]
    - [6, 2]
  target: {shape: circle, radius: 45}              # one place per UAV, around the user
obstacles: []
sensing:
  model: ranging                                   # ranging | bearing | hybrid
  ranging: {sigma_sh_db: 3.4, path_loss_exponent: 2, nlos_bias_db: 3, noise: gaussian}
  bearing: {sigma_deg: 10}
  xi: 1
control: {speed: 1.0, dt: 0.1, safety_distance: 0.5, obstacle_distance: 5.0, policy: guarded}
simulation: {steps: 1200, trials: 100, seed: 1, estimator: paper}
