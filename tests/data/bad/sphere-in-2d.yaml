# expect-key: uavs.start.shape
# expect-text: needs dimension: 3
uavs:
  start: {shape: sphere, radius: 10, count: 20}
