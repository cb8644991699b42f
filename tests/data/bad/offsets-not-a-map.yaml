# expect-key: sensing.ranging.offsets_m
# expect-text: expected a map from node ids
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, offsets_m: [0.1, 0.2]}
