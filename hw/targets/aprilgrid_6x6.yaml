# Kalibr's AprilGrid of the reference platform: 6 x 6 tags (36h11), 88 mm each, 26.4 mm apart
# (tagSpacing is the gap over the tag size). Print it with `omni calib target --out grid.pdf` at
# 100% (no "fit to page"; on A0: the grid and its corner squares are 0.71 m square), then measure one tag: its black
# edge must be 88 mm. Where it is not, put what you measured in tagSize (a copy of this file).
target_type: aprilgrid
tagCols: 6
tagRows: 6
tagSize: 0.088
tagSpacing: 0.3
