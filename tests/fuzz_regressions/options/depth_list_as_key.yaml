stereo:
  ? [a, b]
  : 1
