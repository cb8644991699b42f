# expect-key: uavs.start[0]
# expect-text: is not finite
dimension: 3
uavs:
  start: {shape: helix, radius: 5, pitch: 1, turns: 1e308, count: 3}
