# expect-key: sensing.max_range_m
# expect-text: greater than 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing: {max_range_m: 0}
