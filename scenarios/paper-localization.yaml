# paper-localization — paper Fig. 4 (N = 9) and Fig. 5 (sweep N = 3..20).
# The user (central unit) at the origin, 9 UAVs equally spaced on a circle of radius
# 45 m, UAV 1 at (45, 0): UAV i at angle 2π(i−1)/9. The swarm is static (target = start).
# σ_sh = 3.4 dB, α = 2 (σ0 ≈ 0.3914), σ_b = 3 dB, σ0_b = 10°, ξ = 1; no obstacles.
# Every key is written out; none relies on a default.
version: 1
name: paper-localization
dimension: 2
user: [0, 0]
uavs:
  start: {shape: circle, radius: 45, count: 9}     # UAV 1 first: the frame reference
  target: {shape: circle, radius: 45}              # the same circle: one place per UAV
obstacles: []
sensing:
  model: ranging                                   # ranging | bearing | hybrid
  ranging: {sigma_sh_db: 3.4, path_loss_exponent: 2, nlos_bias_db: 3, noise: gaussian}
  bearing: {sigma_deg: 10}
  xi: 1
control: {speed: 1.0, dt: 0.1, safety_distance: 0.5, obstacle_distance: 5.0, policy: guarded}
simulation: {steps: 1200, trials: 100, seed: 1, estimator: paper}
