# swarm-1000 — a thousand UAVs with a 20 m sensing range: only pairs within 20 m
# measure (≈ 40 neighbours each), so the measurement graph and the Fisher information are
# sparse. 1000 UAVs launch from a 32-column grid of 5 m spacing next to the user (a 160 m
# hall) and spread to a grid of 6 m spacing. The paper's sensing and control parameters
# otherwise; one trial of 300 steps (a Monte Carlo of 1000 UAVs is a batch job, not a
# default). Every key is written out.
version: 1
name: swarm-1000
dimension: 2
user: [0, 0]
uavs:
  start: {shape: grid, spacing: 5, count: 1000, columns: 32}   # the first listed at (5, 0), next to the user
  target: {shape: grid, spacing: 6, columns: 32}                # one place per UAV
  reference: auto   # UAV 1 (the frame's +x): the UAV whose launch bounds the frame's heading best
obstacles: []
sensing:
  model: ranging                                   # ranging | bearing | hybrid
  ranging: {sigma_sh_db: 3.4, path_loss_exponent: 2, nlos_bias_db: 3, noise: gaussian}
  bearing: {sigma_deg: 10}
  xi: 1
  max_range_m: 20
control: {speed: 1.0, dt: 0.1, safety_distance: 0.5, obstacle_distance: 5.0, policy: guarded, actuation_noise_m: 0.05}
simulation: {steps: 300, trials: 1, seed: 1, estimator: paper}
