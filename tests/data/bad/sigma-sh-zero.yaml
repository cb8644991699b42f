# expect-key: sensing.ranging.sigma_sh_db
# expect-text: greater than 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {sigma_sh_db: 0}
