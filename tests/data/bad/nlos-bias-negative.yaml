# expect-key: sensing.ranging.nlos_bias_db
# expect-text: ≥ 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {nlos_bias_db: -0.5}
