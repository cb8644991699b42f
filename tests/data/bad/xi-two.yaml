# expect-key: sensing.xi
# expect-text: 0 or 1
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing: {xi: 2}
