# omni vio preset: a finer cylindrical camera (400x300 over the same 190 x 102 deg as the default
# 320x240), the estimator's pixel noise scaled with it (the same noise in angle).
#
#   omni vio flight.mcap --config batch_vio/presets/fine.yaml --out vio.tum
#
# A 640x360 fisheye of the reference rig resolves 0.31 deg/px at its centre and 0.44 deg/px at
# 90 deg off axis; the default cylinder's 0.59 deg/px throws part of that away, 400 px (0.48 deg/px)
# keeps more of it. Measured on 42 simulated 30 s flights at 640x360 (README, "A finer cylinder"):
# four cameras' mean ATE 0.280 -> 0.234 cm (24 flights on four rigs), 0.327 -> 0.297 (12, seed 5),
# 0.441 -> 0.472 (6 hard ones: image noise 4, 3 ms exposure); omni vio ~10% slower on one core.
frontend:
  cylinder_width: 400
  cylinder_height: 300
estimator:
  pixel_sigma: 0.25
  pixel_sigma_per_s: 0.125
  huber_px: 0.1875
