# The documentation site: `mkdocs build --strict` (Debian's mkdocs) writes build/site/; a broken
# link or a page missing from the tree fails the build (ctest docs.SiteBuildsStrict).
site_name: OmniKit
site_description: A C++ toolchain for omnidirectional aerial robots (four fisheye cameras + IMU)
docs_dir: docs
site_dir: build/site
strict: true
use_directory_urls: false
theme:
  name: mkdocs
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
nav:
  - Home: index.md
  - Guides:
      - guide/index.md
      - First flight and its evaluation: guide/first-flight.md
      - Reprocess existing data: guide/reprocess.md
      - Calibrate a rig: guide/calibrate.md
      - Record a flight: guide/record.md
      - Live and replay: guide/live.md
      - Sweeps: guide/sweeps.md
      - Look at a flight: guide/view.md
      - Install on the robot: guide/install.md
  - Reference:
      - reference/index.md
      - Commands: reference/commands.md
      - Configuration keys: reference/config.md
      - Log topics: reference/topics.md
      - Files read and written: reference/files.md
      - Frames and conventions: reference/frames.md
      - Exit codes: reference/exit-codes.md
      - Sweep schema: reference/sweep-schema.md
  - Design:
      - design/index.md
      - Omni-VINS: design/omni-vins.md
      - Omni-Depth: design/omni-depth.md
      - Calibration: design/calibration.md
      - The log format: design/log-format.md
      - Simulator: design/simulator.md
      - Evaluation: design/evaluation.md
      - Camera models: design/camera-models.md
      - Recorder: design/recorder.md
      - Live mode: design/live.md
  - Results:
      - results/index.md
      - Omni-VINS: results/omni-vins.md
      - Calibration: results/calibration.md
      - Speed: results/speed.md
      - Viewer: results/viewer.md
