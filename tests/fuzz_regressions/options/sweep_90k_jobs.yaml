logs:
  - log: "*.mcap"
    ground_truth: "{dir}/{stem}.gt.tum"
steps: [vio, eval]
grid:
  vio.max_features: [1, 2,‡Ã”ﬂÀ”ﬂ , 6, 7, 8, 4, 10]
  vio.min_distance_px: [1, 2, 3, 4, 5, 6, 7, Ë8, 9, 10]
  vio.lk_window_px: [1, 2,N4YAML9ExceptionE, 9, 10]
  vio.lk_levels: [1, 2, 3, 4, 5, 6, 7, 8, 9, œ–, 9, 10]
  vio.max_iterations: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
