# expect-key: sensing.ranging.offsets_m
# expect-text: a node id in [0, 3]
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, offsets_m: {4: 0.1}}
