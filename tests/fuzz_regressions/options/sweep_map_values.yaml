logs:
  - log: a.mcap
    ground_truth: a.gt.tum
steps: [vio, eval]
grid:
  vio.cameras: [{a: 1}]
  ? [x]
  : [1]
