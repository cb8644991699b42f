# expect-key: uavs.start[0]
# expect-text: UAV 1's start (2, 0) is
# The navigation checks number the UAVs as listed (the first listed here is flown as UAV 3).
uavs:
  start: [[2, 0], [3, 2], [0, 4]]
  reference: 3
obstacles:
  - {min: [2.5, -4], max: [3, -3.5]}
