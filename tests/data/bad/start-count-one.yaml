# expect-key: uavs.start.count
# expect-text: integer in [2,
uavs:
  start: {shape: circle, radius: 10, count: 1}
