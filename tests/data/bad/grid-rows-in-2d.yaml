# expect-key: uavs.start.rows
# expect-text: 3-D grid
uavs:
  start: {shape: grid, spacing: 3, rows: 2, count: 8}
