# omni vio preset: a finer cylindrical camera (400x300 over the same 190 x 102 deg as the default
# 320x240), with every threshold and noise given in pixels scaled with it (the same in angle as the
# defaults; the windows, the features' spacing and the LK's step tolerance stay in pixels).
#
#   omni vio flight.mcap --config batch_vio/presets/fine.yaml --out vio.tum
#
# A 640x360 fisheye of the reference rig resolves 0.31 deg/px at its centre and 0.44 deg/px at
# 90 deg off axis; the default cylinder's 0.59 deg/px throws part of that away, 400 px (0.48 deg/px)
# keeps more of it. Measured on 42 simulated 30 s flights at 640x360 (README, "A finer cylinder"):
# four cameras' mean ATE 0.280 -> 0.230 cm (24 flights on four rigs), 0.327 -> 0.316 (12, seed 5),
# 0.441 -> 0.427 (6 hard ones: image noise 4, 3 ms exposure, IMU biases); on the long six-case
# table (scripts/table_vio, 58-69 m) 0.46-0.77 -> 0.35-0.71 cm, 2.0-2.6x cameras 0,1's. omni vio
# takes 10% more time.
frontend:
  cylinder_width: 400
  cylinder_height: 300
  fb_threshold_px: 1.25
  ransac_threshold_px: 1.875
  cross_epipolar_px: 2.5
  refine_max_shift_px: 2.5
estimator:
  pixel_sigma: 0.25
  pixel_sigma_per_s: 0.125
  huber_px: 0.1875
  outlier_px: 7.5
  keyframe_parallax_px: 10
