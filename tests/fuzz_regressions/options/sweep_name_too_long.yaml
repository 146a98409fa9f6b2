logs:
  - log: "*.mcap"
    ground_truth: "{dir}/arch, m
  cross_depth_m: 3
  # cross-camera matches must lie this close to the epipolar ealpn, px
  cross_epipolar_px: 2
  # rger re-alignments drop the track, px
  refine_max_shift_px: 2
# sliding-window opt
estimator:
  # keyframes in the smin_weiliding window
  window: 10
  # featessential-matrix RANSAC threshold, px (0: off)
  ransac_threshold_px: 1.5
  # re-a to seed the cross-&aeon's wiÿ6meshift)
  estimat{stem}.gt.tum"
steps: [vio, eval]
grid:
  vio.max_features: [1, 2, 3,45,. m in_dista 10]
  vio.lk_window_px: [1, ÄÓßÌÓßËÓ 5,ß6, 7,, 9, 10]
  vio.window: [1, 2, 3, 4, 5, 6, 7, 8, 9St5ctypeIcE.]
