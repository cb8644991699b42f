# expect-key: sensing.ranging.offsets_m.2
# expect-text: a range offset in m
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, offsets_m: {2: near}}
