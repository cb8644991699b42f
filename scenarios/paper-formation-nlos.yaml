# paper-formation-nlos — the paper's formation-control experiment in NLOS.
# As paper-formation-los, plus two box obstacles [−26,−20]×[4,12] and [12,18]×[6,12]:
# links crossing them are NLOS (ranging σ0 grows by σ_b, bearings become outliers) and
# the controller keeps d_O = 5 m of clearance from them.
# σ_sh = 3.4 dB, α = 2, σ_b = 3 dB, σ0_b = 10°, ξ = 1, d_S = 0.5 m, d_O = 5 m,
# v = 1 m/s, Δt = 0.1 s, K = 1200 steps, N_MC = 100, seed 1.
# Every key is written out; none relies on a default.
version: 1
name: paper-formation-nlos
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
obstacles:
  - {min: [-26, 4], max: [-20, 12]}
  - {min: [12, 6], max: [18, 12]}
sensing:
  model: ranging                                   # ranging | bearing | hybrid
  ranging: {sigma_sh_db: 3.4, path_loss_exponent: 2, nlos_bias_db: 3, noise: gaussian}
  bearing: {sigma_deg: 10}
  xi: 1
control: {speed: 1.0, dt: 0.1, safety_distance: 0.5, obstacle_distance: 5.0, policy: guarded}
simulation: {steps: 1200, trials: 100, seed: 1, estimator: paper}
