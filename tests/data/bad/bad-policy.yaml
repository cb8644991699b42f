# expect-key: control.policy
# expect-text: paper|guarded
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {policy: Guarded}
