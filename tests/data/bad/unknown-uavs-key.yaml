# expect-key: uavs.targets
# expect-text: unknown key
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  targets: {shape: circle, radius: 45}
