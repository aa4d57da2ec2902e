space_yaml: "# The fourth study's space (2026-12-20): the guarded study's 13 fields,\
  \ centred on where the earlier bests\n# sat, plus fields no earlier study searched:\
  \ the swing PD, the trunk height, the touchdown depth, the\n# stance damping, the\
  \ estimator's noises and the roll/pitch/yaw-rate weights. Foot slip is the largest\n\
  # term of field_payload_1kg's score (0.05 x 1.6 m of the 0.24) and none of the earlier\
  \ fields moved it.\nparams:\n  locomotion.raibert_k: {low: 0.0, high: 0.2}\n  locomotion.step_height:\
  \ {low: 0.035, high: 0.09}\n  locomotion.disturbance_tau: {low: 0.05, high: 2.0,\
  \ log: true}\n  locomotion.terminal_weight: {low: 0.5, high: 6.0, log: true}\n \
  \ locomotion.q_weights[0]: {low: 10.0, high: 60.0, log: true}\n  locomotion.q_weights[1]:\
  \ {low: 10.0, high: 60.0, log: true}\n  locomotion.q_weights[2]: {low: 5.0, high:\
  \ 40.0, log: true}\n  locomotion.q_weights[5]: {low: 15.0, high: 80.0, log: true}\n\
  \  locomotion.q_weights[8]: {low: 0.3, high: 5.0, log: true}\n  locomotion.q_weights[9]:\
  \ {low: 3.0, high: 30.0, log: true}\n  locomotion.q_weights[10]: {low: 3.0, high:\
  \ 30.0, log: true}\n  locomotion.gait_period: {choices: [0.35, 0.4, 0.45]}\n  locomotion.mu:\
  \ {low: 0.3, high: 0.6}\n  locomotion.touchdown_speed: {low: 0.1, high: 0.6}\n \
  \ locomotion.r_weight: {low: 3.0e-6, high: 5.0e-5, log: true}\n  locomotion.swing_kp[0]:\
  \ {low: 1500.0, high: 6000.0, log: true}\n  locomotion.swing_kp[2]: {low: 1500.0,\
  \ high: 6000.0, log: true}\n  locomotion.swing_kd[0]: {low: 30.0, high: 120.0, log:\
  \ true}\n  locomotion.swing_kd[2]: {low: 30.0, high: 120.0, log: true}\n  locomotion.body_height:\
  \ {low: 0.26, high: 0.32}\n  locomotion.touchdown_depth: {low: 0.0, high: 0.01}\n\
  \  locomotion.stance_kd: {low: 0.0, high: 1.5}\n  locomotion.kf_foot_vel_noise:\
  \ {low: 0.02, high: 0.2, log: true}\n  locomotion.kf_accel_noise: {low: 0.2, high:\
  \ 2.0, log: true}\n"
scenarios:
- field_payload_1kg
- stand_push
- corridor_door
- goto
train_seeds:
- 0
- 1
- 2
heldout_seeds:
- 100
- 101
- 102
sampler: random
multi_objective: false
seed: 0
scenarios_file: null
backend: cpu
population: 16
start_points:
- locomotion.raibert_k: 0.05772347377428189
  locomotion.step_height: 0.052158290188755396
  locomotion.disturbance_tau: 0.11188034364354048
  locomotion.terminal_weight: 1.445645365751208
  locomotion.q_weights[0]: 25.0
  locomotion.q_weights[1]: 25.0
  locomotion.q_weights[2]: 16.803304413070233
  locomotion.q_weights[5]: 25.84038030511988
  locomotion.q_weights[8]: 1.0
  locomotion.q_weights[9]: 9.171547857687472
  locomotion.q_weights[10]: 11.380220264139888
  locomotion.gait_period: 0.4
  locomotion.mu: 0.4
  locomotion.touchdown_speed: 0.3
  locomotion.r_weight: 1.0e-05
  locomotion.swing_kp[0]: 3000.0
  locomotion.swing_kp[2]: 3000.0
  locomotion.swing_kd[0]: 100.0
  locomotion.swing_kd[2]: 100.0
  locomotion.body_height: 0.31
  locomotion.touchdown_depth: 0.003
  locomotion.stance_kd: 0.0
  locomotion.kf_foot_vel_noise: 0.05
  locomotion.kf_accel_noise: 0.5
- locomotion.raibert_k: 0.05772347377428189
  locomotion.step_height: 0.052158290188755396
  locomotion.disturbance_tau: 0.11188034364354048
  locomotion.terminal_weight: 1.445645365751208
  locomotion.q_weights[0]: 25.0
  locomotion.q_weights[1]: 25.0
  locomotion.q_weights[2]: 16.803304413070233
  locomotion.q_weights[5]: 25.84038030511988
  locomotion.q_weights[8]: 1.0
  locomotion.q_weights[9]: 9.171547857687472
  locomotion.q_weights[10]: 11.380220264139888
  locomotion.gait_period: 0.4
  locomotion.mu: 0.4
  locomotion.touchdown_speed: 0.3
  locomotion.r_weight: 1.0e-05
  locomotion.swing_kp[0]: 3000.0
  locomotion.swing_kp[2]: 3000.0
  locomotion.swing_kd[0]: 100.0
  locomotion.swing_kd[2]: 100.0
  locomotion.body_height: 0.3
  locomotion.touchdown_depth: 0.003
  locomotion.stance_kd: 0.0
  locomotion.kf_foot_vel_noise: 0.05
  locomotion.kf_accel_noise: 0.5
- locomotion.raibert_k: 0.05772347377428189
  locomotion.step_height: 0.052158290188755396
  locomotion.disturbance_tau: 0.11188034364354048
  locomotion.terminal_weight: 1.445645365751208
  locomotion.q_weights[0]: 25.0
  locomotion.q_weights[1]: 25.0
  locomotion.q_weights[2]: 16.803304413070233
  locomotion.q_weights[5]: 25.84038030511988
  locomotion.q_weights[8]: 1.0
  locomotion.q_weights[9]: 9.171547857687472
  locomotion.q_weights[10]: 11.380220264139888
  locomotion.gait_period: 0.4
  locomotion.mu: 0.4
  locomotion.touchdown_speed: 0.3
  locomotion.r_weight: 1.0e-05
  locomotion.swing_kp[0]: 3000.0
  locomotion.swing_kp[2]: 3000.0
  locomotion.swing_kd[0]: 80.0
  locomotion.swing_kd[2]: 80.0
  locomotion.body_height: 0.31
  locomotion.touchdown_depth: 0.003
  locomotion.stance_kd: 0.0
  locomotion.kf_foot_vel_noise: 0.05
  locomotion.kf_accel_noise: 0.5
- locomotion.raibert_k: 0.05772347377428189
  locomotion.step_height: 0.052158290188755396
  locomotion.disturbance_tau: 0.11188034364354048
  locomotion.terminal_weight: 1.445645365751208
  locomotion.q_weights[0]: 25.0
  locomotion.q_weights[1]: 25.0
  locomotion.q_weights[2]: 16.803304413070233
  locomotion.q_weights[5]: 25.84038030511988
  locomotion.q_weights[8]: 1.0
  locomotion.q_weights[9]: 9.171547857687472
  locomotion.q_weights[10]: 11.380220264139888
  locomotion.gait_period: 0.4
  locomotion.mu: 0.4
  locomotion.touchdown_speed: 0.3
  locomotion.r_weight: 1.0e-05
  locomotion.swing_kp[0]: 3000.0
  locomotion.swing_kp[2]: 3000.0
  locomotion.swing_kd[0]: 120.0
  locomotion.swing_kd[2]: 120.0
  locomotion.body_height: 0.31
  locomotion.touchdown_depth: 0.003
  locomotion.stance_kd: 0.0
  locomotion.kf_foot_vel_noise: 0.05
  locomotion.kf_accel_noise: 0.5
- locomotion.raibert_k: 0.05772347377428189
  locomotion.step_height: 0.052158290188755396
  locomotion.disturbance_tau: 0.11188034364354048
  locomotion.terminal_weight: 1.445645365751208
  locomotion.q_weights[0]: 25.0
  locomotion.q_weights[1]: 25.0
  locomotion.q_weights[2]: 16.803304413070233
  locomotion.q_weights[5]: 25.84038030511988
  locomotion.q_weights[8]: 1.0
  locomotion.q_weights[9]: 9.171547857687472
  locomotion.q_weights[10]: 11.380220264139888
  locomotion.gait_period: 0.4
  locomotion.mu: 0.4
  locomotion.touchdown_speed: 0.3
  locomotion.r_weight: 1.0e-05
  locomotion.swing_kp[0]: 4000.0
  locomotion.swing_kp[2]: 4000.0
  locomotion.swing_kd[0]: 100.0
  locomotion.swing_kd[2]: 100.0
  locomotion.body_height: 0.31
  locomotion.touchdown_depth: 0.003
  locomotion.stance_kd: 0.0
  locomotion.kf_foot_vel_noise: 0.05
  locomotion.kf_accel_noise: 0.5
- locomotion.raibert_k: 0.05772347377428189
  locomotion.step_height: 0.052158290188755396
  locomotion.disturbance_tau: 0.11188034364354048
  locomotion.terminal_weight: 1.445645365751208
  locomotion.q_weights[0]: 25.0
  locomotion.q_weights[1]: 25.0
  locomotion.q_weights[2]: 16.803304413070233
  locomotion.q_weights[5]: 25.84038030511988
  locomotion.q_weights[8]: 1.0
  locomotion.q_weights[9]: 9.171547857687472
  locomotion.q_weights[10]: 11.380220264139888
  locomotion.gait_period: 0.4
  locomotion.mu: 0.4
  locomotion.touchdown_speed: 0.3
  locomotion.r_weight: 1.0e-05
  locomotion.swing_kp[0]: 3000.0
  locomotion.swing_kp[2]: 3000.0
  locomotion.swing_kd[0]: 100.0
  locomotion.swing_kd[2]: 100.0
  locomotion.body_height: 0.32
  locomotion.touchdown_depth: 0.003
  locomotion.stance_kd: 0.0
  locomotion.kf_foot_vel_noise: 0.05
  locomotion.kf_accel_noise: 0.5
objective: target_guarded
guard_slack: 0.03
