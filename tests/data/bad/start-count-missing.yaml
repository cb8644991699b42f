# expect-key: uavs.start.count
# expect-text: required key missing
uavs:
  start: {shape: circle, radius: 10}
