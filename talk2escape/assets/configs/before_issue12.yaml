# The package defaults before issue 12 chose the odometry and tracker settings by drift against cost
# (docs/odometry.md, "Cost vs drift"): kiss-icp at 10 Hz on full-resolution depth, 6 points per voxel, 100
# iterations to a 1e-4 convergence, its own 1.5 x voxel ICP source, the tracker's smoothing every 500 Hz tick.
# For reproducing results measured before 2026-12-18 with the defaults of their day; about 3-5x the CPU.
camera:
  depth_width: null
tracker:
  control_every_ticks: 1
odometry:
  rate_hz: 10.0
  source_voxel_scale: 1.5
  max_points_per_voxel: 6
  max_iterations: 100
  convergence: 0.0001
