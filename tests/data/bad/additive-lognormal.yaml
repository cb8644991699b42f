# expect-key: sensing.ranging.noise
# expect-text: expected gaussian
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, sigma_m: 0.1, noise: lognormal}
