# expect-key: uavs.start.radius
# expect-text: spacing
uavs:
  start: {shape: grid, spacing: 3, radius: 4, count: 8}
