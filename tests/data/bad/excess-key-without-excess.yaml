# expect-key: sensing.ranging.excess_mean_m
# expect-text: noise is not excess
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, sigma_m: 0.1, excess_mean_m: 0.5}
