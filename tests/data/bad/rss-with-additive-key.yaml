# expect-key: sensing.ranging.sigma_m
# expect-text: a key of the additive law
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {sigma_sh_db: 3.4, sigma_m: 0.1}
