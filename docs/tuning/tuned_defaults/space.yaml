# The search space of the tuned defaults: 24 locomotion fields, the MPC weights and timing, the gait, the swing PD,
# the trunk height, the touchdown, the stance damping and the estimator's noises. The start points (start_points/)
# vary the two that helped most in one-at-a-time scans: the swing damping and the trunk height.
params:
  locomotion.raibert_k: {low: 0.0, high: 0.2}
  locomotion.step_height: {low: 0.035, high: 0.09}
  locomotion.disturbance_tau: {low: 0.05, high: 2.0, log: true}
  locomotion.terminal_weight: {low: 0.5, high: 6.0, log: true}
  locomotion.q_weights[0]: {low: 10.0, high: 60.0, log: true}
  locomotion.q_weights[1]: {low: 10.0, high: 60.0, log: true}
  locomotion.q_weights[2]: {low: 5.0, high: 40.0, log: true}
  locomotion.q_weights[5]: {low: 15.0, high: 80.0, log: true}
  locomotion.q_weights[8]: {low: 0.3, high: 5.0, log: true}
  locomotion.q_weights[9]: {low: 3.0, high: 30.0, log: true}
  locomotion.q_weights[10]: {low: 3.0, high: 30.0, log: true}
  locomotion.gait_period: {choices: [0.35, 0.4, 0.45]}
  locomotion.mu: {low: 0.3, high: 0.6}
  locomotion.touchdown_speed: {low: 0.1, high: 0.6}
  locomotion.r_weight: {low: 3.0e-6, high: 5.0e-5, log: true}
  locomotion.swing_kp[0]: {low: 1500.0, high: 6000.0, log: true}
  locomotion.swing_kp[2]: {low: 1500.0, high: 6000.0, log: true}
  locomotion.swing_kd[0]: {low: 30.0, high: 120.0, log: true}
  locomotion.swing_kd[2]: {low: 30.0, high: 120.0, log: true}
  locomotion.body_height: {low: 0.26, high: 0.32}
  locomotion.touchdown_depth: {low: 0.0, high: 0.01}
  locomotion.stance_kd: {low: 0.0, high: 1.5}
  locomotion.kf_foot_vel_noise: {low: 0.02, high: 0.2, log: true}
  locomotion.kf_accel_noise: {low: 0.2, high: 2.0, log: true}
