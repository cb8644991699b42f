# expect-key: uavs.start
# expect-text: generator
uavs:
  start: 9
