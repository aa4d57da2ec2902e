# The slow odometry and tracker settings, overlaid on the defaults: kiss-icp at 10 Hz on full-resolution depth,
# 6 points per voxel, 100 iterations to a 1e-4 convergence, a 1.5 x voxel ICP source, the tracker's smoothing
# every 500 Hz tick. About 3-5x the CPU of the defaults, which were chosen against these by drift vs cost
# (docs/odometry.md, "Cost vs drift"); use it to reproduce results measured with them (CHANGELOG.md says which).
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
