# expect-key: uavs.start
# expect-text: required key missing
name: nothing-to-fly
