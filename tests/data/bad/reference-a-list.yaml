# expect-key: uavs.reference
# expect-text: expected a UAV of the lists, an integer 1…4, or auto (the one numbered 1), got a list (line 5)
uavs:
  start: [[2, 0], [2, -2], [2, 2], [4, 0]]
  reference: [auto]
