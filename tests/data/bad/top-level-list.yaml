# expect-key:
# expect-text: top level
- uavs
- sensing
