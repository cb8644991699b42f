# expect-key:
# expect-text: empty file
