# expect-key: uavs.start.spacing
# expect-text: required key missing
uavs:
  start: {shape: grid, count: 20}
