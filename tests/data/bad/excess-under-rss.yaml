# expect-key: sensing.ranging.noise
# expect-text: expected sensing.ranging.law additive
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {noise: excess}
