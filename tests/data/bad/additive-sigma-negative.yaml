# expect-key: sensing.ranging.sigma_m
# expect-text: -0.1
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, sigma_m: -0.1}
