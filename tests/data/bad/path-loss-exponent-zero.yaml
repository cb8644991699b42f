# expect-key: sensing.ranging.path_loss_exponent
# expect-text: greater than 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {path_loss_exponent: 0}
