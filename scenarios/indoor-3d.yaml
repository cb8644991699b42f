# indoor-3d — a multi-storey atrium: a 40 m × 40 m hall, 12 m high, with four
# corner pillars and balcony slabs along two walls at the first floor (z 4.5–5 m). The user
# stands on the floor at the centre holding the device 1 m up; 16 UAVs launch from a 4 × 4
# grid of 3 m spacing on the floor (z = 1 m, coplanar with the user) and climb to two stacked
# rings of 8 (radius 12 m, 4 m apart, the upper one turned by 22.5°) around the user: UAVs 1
# and 2 on the lower ring keep the frame's xy-plane level (a helix target would tilt it: the
# frame puts UAV 2 in its xy-plane, and no helix point but UAV 1 lies level with the user).
# Hybrid sensing: with ranges only the coplanar launch is unobservable in z (a reflection
# through the floor plane, reported); the elevation of the bearings fixes it. The paper's sensing and control parameters
# otherwise. Every key is written out.
version: 1
name: indoor-3d
dimension: 3
user: [0, 0, 1]
uavs:
  start: {shape: grid, spacing: 3, count: 16, columns: 4, rows: 4}   # UAV 1 at (3, 0, 1)
  target:                                         # relative frame: two stacked rings of 8, r = 12 m, 4 m apart
    - [12, 0, 0]
    - [8.4853, 8.4853, 0]
    - [0, 12, 0]
    - [-8.4853, 8.4853, 0]
    - [-12, 0, 0]
    - [-8.4853, -8.4853, 0]
    - [0, -12, 0]
    - [8.4853, -8.4853, 0]
    - [11.0866, 4.5922, 4]
    - [4.5922, 11.0866, 4]
    - [-4.5922, 11.0866, 4]
    - [-11.0866, 4.5922, 4]
    - [-11.0866, -4.5922, 4]
    - [-4.5922, -11.0866, 4]
    - [4.5922, -11.0866, 4]
    - [11.0866, -4.5922, 4]
obstacles:
  - {min: [-20, -20, 0], max: [-17, -17, 12]}      # corner pillars
  - {min: [17, -20, 0], max: [20, -17, 12]}
  - {min: [-20, 17, 0], max: [-17, 20, 12]}
  - {min: [17, 17, 0], max: [20, 20, 12]}
  - {min: [18, -17, 4.5], max: [20, 17, 5]}        # balcony slabs, first floor
  - {min: [-20, -17, 4.5], max: [-18, 17, 5]}
sensing:
  model: hybrid                                    # ranging | bearing | hybrid
  ranging: {sigma_sh_db: 3.4, path_loss_exponent: 2, nlos_bias_db: 3, noise: gaussian}
  bearing: {sigma_deg: 10}                         # azimuth and elevation, each
  xi: 1
control: {speed: 1.0, dt: 0.1, safety_distance: 0.5, obstacle_distance: 5.0, policy: guarded, actuation_noise_m: 0.05}
simulation: {steps: 600, trials: 100, seed: 1, estimator: paper}
