# expect-key: uavs.target.pitch
# expect-text: greater than 0
dimension: 3
uavs:
  start: {shape: grid, spacing: 3, count: 8}
  target: {shape: helix, radius: 10, pitch: -2}
