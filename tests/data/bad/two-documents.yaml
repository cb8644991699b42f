# expect-key:
# expect-text: one YAML document
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
---
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
