# corridor-walk — a moving user (the paper's future work): the user walks 60 m down
# a 32 m wide corridor at 0.5 m/s (1200 steps) and stops; 9 UAVs hold a 10 m circle around
# it. The relative frame moves with the user, so the formation, given in that frame, follows.
# The EKF knows the user's own steps; the guarded controller keeps d_S from the user plus its
# step. The paper's sensing and control parameters otherwise. Every key is written out.
version: 1
name: corridor-walk
dimension: 2
user: {path: [[0, 0], [60, 0]], speed: 0.5}        # waypoints [m], walking speed [m/s]
uavs:
  start: {shape: circle, radius: 10, count: 9}     # UAV 1 at (10, 0): the frame reference
  target: {shape: circle, radius: 10}              # relative frame: the same circle around the user
obstacles:                                         # the corridor's walls
  - {min: [-20, 16], max: [90, 20]}
  - {min: [-20, -20], max: [90, -16]}
sensing:
  model: ranging                                   # ranging | bearing | hybrid
  ranging: {sigma_sh_db: 3.4, path_loss_exponent: 2, nlos_bias_db: 3, noise: gaussian}
  bearing: {sigma_deg: 10}
  xi: 1
control: {speed: 1.0, dt: 0.1, safety_distance: 0.5, obstacle_distance: 5.0, policy: guarded, actuation_noise_m: 0.05}
simulation: {steps: 1500, trials: 100, seed: 1, estimator: ekf}
