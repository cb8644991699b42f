# expect-key: name
# expect-text: scenario name
name: [a, b]
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
