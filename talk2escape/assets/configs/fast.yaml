# The episode speed settings of issue 12, measured on `t2e bench odometry` (docs/odometry.md): about 2.4x
# less CPU per simulated second. Opt-in: `t2e run --config talk2escape/assets/configs/fast.yaml`. They change
# the closed loop (the rescue episode of the README is not rescued with them), so the landed results keep
# the defaults until campaigns are re-measured.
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
