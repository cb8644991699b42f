# expect-key: sensing.ranging.noise
# expect-text: gaussian|lognormal
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {noise: uniform}
