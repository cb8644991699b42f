# expect-key: uavs.start
# expect-text: required key missing
uavs:
  target: {shape: circle, radius: 45}
