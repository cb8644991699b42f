# expect-key: uavs.target[0]
# expect-text: UAV 1 defines the relative frame's +x axis
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  target: [[0, 10], [10, 0], [-10, 0]]
