# expect-key: uavs.start.center
# expect-text: unknown key
uavs:
  start: {shape: circle, radius: 10, count: 5, center: [1, 1]}
