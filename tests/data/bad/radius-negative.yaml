# expect-key: uavs.target.radius
# expect-text: greater than 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  target: {shape: circle, radius: -1}
