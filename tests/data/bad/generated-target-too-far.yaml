# expect-key: uavs.target[0]
# expect-text: (from the circle generator of uavs.target) is too far out
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  target: {shape: circle, radius: 1e300}
