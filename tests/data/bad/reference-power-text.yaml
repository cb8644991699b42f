# expect-key: sensing.ranging.reference_power_dbm
# expect-text: received power at 1 m
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {reference_power_dbm: loud}
