# expect-key: uavs.start.shape
# expect-text: circle
uavs:
  start: {shape: square, radius: 10, count: 4}
