# expect-key: sensing.ranging.sigma_sh
# expect-text: sigma_sh_db
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {sigma_sh: 3.4}
