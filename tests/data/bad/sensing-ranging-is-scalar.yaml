# expect-key: sensing.ranging
# expect-text: map
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: 3.4
