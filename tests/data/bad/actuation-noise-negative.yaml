# expect-key: control.actuation_noise_m
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {actuation_noise_m: -0.1}
