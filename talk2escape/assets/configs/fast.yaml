# The episode speed settings chosen on `t2e bench odometry` by drift against cost (docs/odometry.md). They are
# the package defaults; this file repeats them so that a command that names it runs the same whatever the
# defaults become. The slower settings they replaced are odometry_10hz.yaml.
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
