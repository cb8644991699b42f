# expect-key: uavs.start.radius
# expect-text: greater than 0
uavs:
  start: {shape: circle, radius: 0, count: 4}
