# expect-key: sensing.ranging.excess_probability
# expect-text: expected a probability in (0, 1), got 1
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, sigma_m: 0.1, noise: excess, excess_probability: 1}
