# The episode speed settings of issue 12, measured on `t2e bench odometry` (docs/odometry.md). Since
# 2026-12-18 they are the package defaults; this file stays so that the commands written with
# `--config talk2escape/assets/configs/fast.yaml` run as they did. The earlier defaults are
# before_issue12.yaml.
camera:
  depth_width: 320
tracker:
  control_every_ticks: 5
odometry:
  rate_hz: 5.0
  max_points_per_voxel: 3
  max_iterations: 20
  convergence: 0.001
  source_voxel_scale: 2.0  # ICP source at 0.08 m: a third less ICP time, drift within the bench's spread
