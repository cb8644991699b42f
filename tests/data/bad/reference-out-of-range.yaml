# expect-key: uavs.reference
# expect-text: a UAV of the lists, 1…4 (the one numbered 1), got 5
uavs:
  start: [[2, 0], [2, -2], [2, 2], [4, 0]]
  reference: 5
