logs:
  - log: "*.mcap"
    ground_truth: "{dir}/{stem}.gt.tum"
steps: [vio, eval]
grid:
  vio.max_features: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  vio.min_distance_px: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  vio.lk_window_px: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  vio.lk_levels: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  vio.window: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  vio.max_iterations: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
