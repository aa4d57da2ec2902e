# t2e tune: the base configuration with trial 4's parameters (score 0.44665 on field_payload_1kg, stand_push, corridor_door, goto, training seeds [0, 1, 2])
# locomotion.raibert_k: 0.05772347377428189
# locomotion.step_height: 0.052158290188755396
# locomotion.disturbance_tau: 0.11188034364354048
# locomotion.terminal_weight: 1.445645365751208
# locomotion.q_weights[0]: 25.0
# locomotion.q_weights[1]: 25.0
# locomotion.q_weights[2]: 16.803304413070233
# locomotion.q_weights[5]: 25.84038030511988
# locomotion.q_weights[8]: 1.0
# locomotion.q_weights[9]: 9.171547857687472
# locomotion.q_weights[10]: 11.380220264139888
# locomotion.gait_period: 0.4
# locomotion.mu: 0.4
# locomotion.touchdown_speed: 0.3
# locomotion.r_weight: 1e-05
# locomotion.swing_kp[0]: 3000.0
# locomotion.swing_kp[2]: 3000.0
# locomotion.swing_kd[0]: 120.0
# locomotion.swing_kd[2]: 120.0
# locomotion.body_height: 0.31
# locomotion.touchdown_depth: 0.003
# locomotion.stance_kd: 0.0
# locomotion.kf_foot_vel_noise: 0.05
# locomotion.kf_accel_noise: 0.5
seed: 0
robot:
  model: builtin
  joint_damping: 0.2
  joint_armature: 0.02
  joint_frictionloss: 0.2
  foot_friction: 0.8
  start: standing
servo:
  max_speed: 5.5
  max_torque: 3.0
  kp: 20.0
  damping_ratio: 1.0
  settle_tolerance: 0.017453292519943295
  settle_speed: 0.05
  settle_timeout: 2.0
  mass: 0.082
camera:
  width: 320
  height: 240
  hfov_deg: 87.0
  vfov_deg: 58.0
  depth_min: 0.2
  depth_max: 8.0
  mass: 0.072
  shadows: false
  depth_width: 320
sim:
  timestep: 0.002
  gl: egl
  gravity: 9.81
world:
  name: demo_room
  seed: 0
locomotion:
  estimator: kalman
  mpc_horizon: 10
  mpc_dt: 0.028
  mpc_every_ticks: 14
  mu: 0.4
  fz_max: 150.0
  q_weights:
  - 25.0
  - 25.0
  - 16.803304413070233
  - 20.0
  - 20.0
  - 25.84038030511988
  - 1.0
  - 1.0
  - 1.0
  - 9.171547857687472
  - 11.380220264139888
  - 5.0
  r_weight: 1.0e-05
  terminal_weight: 1.445645365751208
  osqp_eps: 0.0001
  osqp_max_iter: 100
  inertia_scale: 1.0
  payload_mass: 0.166
  disturbance_tau: 0.11188034364354048
  disturbance_max: 3.0
  body_height: 0.31
  max_pos_error: 0.1
  max_yaw_error: 0.2
  lin_accel_limit: 2.0
  yaw_accel_limit: 4.0
  max_vx: 1.0
  max_vy: 0.5
  max_wz: 1.5
  gait_period: 0.4
  step_height: 0.052158290188755396
  raibert_k: 0.05772347377428189
  max_foothold_offset: 0.15
  swing_kp:
  - 3000.0
  - 3000.0
  - 3000.0
  swing_kd:
  - 120.0
  - 60.0
  - 120.0
  stance_kd: 0.0
  swing_joint_damping: false
  joint_damping_comp: 0.2
  joint_friction_comp: 0.2
  touchdown_depth: 0.003
  touchdown_speed: 0.3
  late_contact_phase: 0.25
  leg_contact_detect: false
  leg_contact_force: 120.0
  leg_contact_ticks: 8
  leg_contact_phase:
  - 0.15
  - 0.85
  leg_contact_backoff_speed: 0.15
  leg_contact_backoff_s: 0.6
  stand_up_time: 1.2
  stand_up_kp: 60.0
  stand_up_kd: 2.0
  fall_angle: 1.0
  fall_height: 0.14
  fall_height_s: 0.3
  fall_recovery: null
  recovery_damping_s: 0.3
  recovery_settle_rate: 0.5
  recovery_settle_max_s: 0.3
  recovery_kp: 50.0
  recovery_kd: 2.0
  recovery_stand_up_time: 0.8
  recovery_max_moves: 6
  kf_accel_noise: 0.5
  kf_foot_vel_noise: 0.05
  kf_gain_freeze_tol: 0.0001
  kf_slip_gate: 0.25
  kf_slip_noise: 1.0
  slip_detect: true
  slip_speed: 0.2
  slip_min_stance_phase: 0.15
  slip_confirm_ticks: 3
  slip_force_ratio: 0.35
  slip_min_planned_fz: 30.0
  slip_mu: 0.2
  slip_hold_s: 1.5
  slip_mu_recover_rate: 0.1
  slip_speed_scale: 0.6
  slip_yaw_scale: 0.5
  slip_slow_tau: 0.5
faults:
  preset: none
  seed: null
  gyro_bias_init_dps: null
  gyro_bias_walk_dps_rt_s: null
  leg_odom_scale_error: null
  slip_patches: null
  slip_patch_friction: null
  slip_patch_size_m: null
  slip_event_rate_hz: null
  slip_event_friction: null
  slip_event_duration_s: null
  push_interval_s: null
  push_force_n: null
  push_duration_s: null
  depth_noise_coeff: null
  depth_hole_fraction: null
  dropped_frame_prob: null
  camera_latency_s: null
tracker:
  rate_hz: 10.0
  control_every_ticks: 5
  horizon: 12
  horizon_dt: 0.15
  max_vx: 0.6
  min_vx: -0.2
  max_vy: 0.25
  max_wz: 1.0
  max_accel: 0.8
  max_yaw_accel: 2.0
  max_jerk: 4.0
  max_yaw_jerk: 8.0
  goal_tolerance: 0.08
  arrive_speed: 0.06
  corner_radius: 0.3
  yaw_tolerance: 0.15
  face_target_beyond: 0.5
  w_pos: 4.0
  w_terminal: 20.0
  w_heading: 3.0
  w_u: 0.05
  w_du: 2.0
  lateral_penalty: 4.0
  stop_distance: 0.35
  safety_half_width: 0.22
  body_front: 0.33
  obstacle_min_height: 0.05
  obstacle_max_height: 0.6
  slip_speed_scale: 0.5
navigation:
  agent: navgpt
  max_steps: 25
  step_timeout_s: 15.0
  while_thinking: hold
  depth_odometry: true
  settle_s: 1.0
  max_step_m: 3.0
  topo_merge_m: 0.5
  max_wall_s: 1800.0
dialogue:
  trigger: deviation
  repeat_radius: 0.5
  repeat_count: 3
  deviation_window: 2
  periodic_every: 5
  oracle: euclidean
  d_th: 1.0
  geodesic_lookahead: 1.0
  pose_source: fused
  human_timeout_s: 60.0
  human_poll_timeout_s: 3.0
  human: terminal
  translator: offline
  min_label_fraction: 0.005
mllm:
  backend: offline
  model: null
  base_url: null
  api_key_env: null
  temperature: 0.0
  timeout_s: 60.0
  max_reasks: 2
  max_tokens: 2048
  cache: null
  replay_from: null
  latency:
    mode: measured
    fixed_s: 3.0
    uniform_s:
    - 2.0
    - 8.0
  preflight: true
  max_consecutive_failures: 6
odometry:
  rate_hz: 5.0
  frame_latency_s: 0.0
  min_range: 0.3
  max_range: 5.0
  stride: 2
  cloud_voxel: 0.03
  depth_median: 5
  floor_clearance: 0.12
  voxel_size: 0.04
  source_voxel_scale: 2.0
  max_points_per_voxel: 3
  initial_threshold: 0.3
  min_motion_th: 0.01
  fixed_threshold: null
  max_iterations: 20
  convergence: 0.001
  threads: 1
  grid_jitter: false
  min_points: 200
  max_speed: 1.5
  max_yaw_rate: 3.0
  gate_chi2: 60.0
  reset_after_rejections: 1
  leg_trans_noise: 0.05
  leg_yaw_noise: 0.01
  leg_yaw_rate_noise: 0.002
  icp_trans_noise: 0.01
  icp_trans_floor: 0.01
  icp_yaw_noise: 0.002
  icp_yaw_scale_noise: 0.05
  reanchor_distance: 20.0
  estimate_leg_bias: true
  scale_walk: 0.002
  bias_walk: 0.0005
  scale_prior: 0.1
  bias_prior: 0.01
bridge:
  rate_hz: 500.0
  move_timeout_s: 1.0
  sportmodestate_hz: 100.0
  truth_hz: 50.0
  frame_rate_hz: 10.0
  servo_rate_hz: 100.0
  damping_kd: 3.0
  stand_down_time: 1.2
  spin_s: 0.0003
  cmd_poll_s: 5.0e-05
  lockstep_wait_s: 0.0
  motor_ambient_c: 32.0
  motor_heating_c_per_nm2: 0.03
  battery_soc: 90
  battery_v: 28.8
  nice: -10
  realtime_priority: 20
  stop_lowstate_at_s: null
  stop_lowstate_after_s: null
  push_after_s: null
  push_force_n: 400.0
  push_duration_s: 0.2
deploy:
  mode: lowlevel
  rate_hz: 500.0
  navigation_rate_hz: 100.0
  stale_state_s: 0.05
  link_timeout_s: 0.5
  min_state_rate_hz: 400.0
  preflight_window_s: 1.0
  max_motor_temperature_c: 70.0
  min_battery_soc: 20
  max_tilt_rad: 0.8
  auto_recover: false
  recovery_timeout_s: 15.0
  max_joint_velocity: 30.0
  limit_debounce_s: 0.01
  max_torque_ratio: 1.1
  shove_accel: 10.0
  shove_hold_s: 0.05
  shove_grace_s: 1.0
  max_estimate_speed: 3.0
  estimate_speed_hold_s: 0.3
  damping_kd: 3.0
  sport_move_hz: 50.0
  release_timeout_s: 10.0
  stand_up_timeout_s: 6.0
  payload_timeout_s: 3.0
  sit_down: true
  swing_damping_on_board: true
  nice: -10
  navigation_nice: -5
  realtime_priority: 20
payload:
  servo_port: /dev/ttyUSB0
  servo_id: 1
  baud: 57600
  servo_direction: 1
  camera_width: 640
  camera_height: 480
  camera_fps: 30
  camera_serial: null
  frame_rate_hz: 10.0
  servo_rate_hz: 100.0
  clock: lowstate
  tick_s: 0.001
console:
  host: 127.0.0.1
  port: 8765
  poll_window_s: 0.0
  max_answer_chars: 500
  state_period_s: 0.2
mjx:
  solver: newton
  iterations: 2
  ls_iterations: 4
  cone: pyramidal
  qp_iterations: 40
  qp_rho: 0.001
  contact_threshold: 8.0
