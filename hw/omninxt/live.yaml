# omni live configuration for the reference rig (hw/omninxt): the recorder's sources (the same
# fields as record.yaml: four triggered fisheyes on USB, the GPIO trigger, PX4's IMU on TELEM2) and
# the live pipeline (section `live`): Omni-VINS on every frame set, Omni-Depth as fast as it can,
# ODOMETRY to PX4 through mavlink-router on the companion computer (UDP 127.0.0.1:14540).
#
#   omni live --config hw/omninxt/live.yaml                       # until Ctrl-C
#   omni live --config hw/omninxt/live.yaml --record flight.mcap  # and record raw data + results
#   omni live --dump-config                                       # every field with its default
#
# Relative paths are relative to this file.
camchain: fisheye_cams.yaml
imu_calibration: imu.yaml
cameras:
  source: v4l2
  # In the rig's camera order (cam0 front-left, cam1 front-right, cam2 rear-right, cam3 rear-left).
  # UVC cameras expose a metadata node after each capture node, hence the even numbers; prefer the
  # stable names under /dev/v4l/by-path/ on the robot.
  devices: [/dev/video0, /dev/video2, /dev/video4, /dev/video6]
  width: 1280
  height: 720
  format: GREY
  fps: 20
  buffers: 6
  exposure_us: 5000      # Fixed: the trigger starts it; the frame stamp is corrected to its middle.
  gain: -1               # Keep the camera's.
  readout_us: 16000      # End-of-frame stamps: 720 rows at ~22 us.
trigger:
  source: gpio-out       # The host drives the cameras' trigger inputs; gpio-in to stamp an external one.
  chip: gpiochip0
  line: 12
  rate_hz: 20
  pulse_us: 1000
imu:
  port: /dev/ttyTHS0     # Jetson UART to the FC's TELEM2.
  baud: 921600
  protocol: mavlink      # HIGHRES_IMU + TIMESYNC; omnikit for the trigger MCU of firmware/.
  timesync_hz: 10
  rate_hz: 500
sets:
  latency_ms: [2.5, 2.5, 2.5, 2.5]  # Mid-exposure after the edge: exposure / 2.
  match_window_ms: 5
  max_wait_ms: 100
writer:
  compression: lz4       # Fast enough for 4 x 1280x720 at 20 Hz on one core (scripts/bench_recorder).
  chunk_s: 1.0           # A crash loses at most the last second.
  chunk_mb: 1            # About one image a chunk: the cheapest for the kernel (scripts/bench_recorder).
  max_queue_mb: 512      # ~7 s of frame sets buffered if the disk stalls; then sets are dropped, counted.
  split_mb: 0
  split_s: 0
  min_free_mb: 2048
live:
  vio_config: ""         # VIO YAML (omni vio --dump-config); "": the defaults.
  depth_config: ""       # Depth YAML (omni depth --dump-config); "": the live defaults (every 2nd pixel).
  depth: true
  mavlink: udp:127.0.0.1:14540
  odometry_rate_hz: 50   # IMU-propagated ODOMETRY between frame sets.
  imu_wait_ms: 30        # A frame set waits this long for the IMU to pass its stamp.
