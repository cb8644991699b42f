# expect-key: sensing.ranging.offsets_m
# expect-text: a key of the additive law
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {offsets_m: {1: 0.1}}
