# An AprilGrid that prints on one A4 sheet in landscape (at 100%, 267 x 206 mm with its margin and
# caption): 6 x 4 tags (36h11), 28 mm each, 8.4 mm apart.
# Enough for intrinsics of a fisheye held close (0.2-0.4 m); for the rig's extrinsics and the
# cameras-to-IMU calibration use the larger aprilgrid_6x6.yaml, seen by two cameras at once.
target_type: aprilgrid
tagCols: 6
tagRows: 4
tagSize: 0.028
tagSpacing: 0.3
