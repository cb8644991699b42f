# expect-key: sensing.ranging.reference_power_dbm
# expect-text: finite
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {reference_power_dbm: .nan}
