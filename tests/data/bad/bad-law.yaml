# expect-key: sensing.ranging.law
# expect-text: rss|additive
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: uwb}
