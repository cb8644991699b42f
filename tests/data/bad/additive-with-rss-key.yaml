# expect-key: sensing.ranging.sigma_sh_db
# expect-text: a key of the rss law
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, sigma_m: 0.1, sigma_sh_db: 3}
