# expect-key: sensing.ranging.sigma_per_m
# expect-text: expected 0 under the excess law
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, sigma_m: 0.1, sigma_per_m: 0.01, noise: excess}
