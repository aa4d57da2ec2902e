space_yaml: "# The third study's space: the 12 fields of ../field_payload_1kg_stand_push/space.yaml\
  \ with the bounds the\n# earlier bests sat on widened (step_height 0.05, raibert_k\
  \ 0.058, disturbance_tau 0.11, terminal_weight\n# 1.45 and q_weights[5] 25.8 were\
  \ at or next to their lower bounds), plus the MPC's force weight.\nparams:\n  locomotion.raibert_k:\
  \ {low: 0.0, high: 0.3}\n  locomotion.step_height: {low: 0.03, high: 0.10}\n  locomotion.disturbance_tau:\
  \ {low: 0.03, high: 2.0, log: true}\n  locomotion.terminal_weight: {low: 0.3, high:\
  \ 10.0, log: true}\n  locomotion.q_weights[2]: {low: 3.0, high: 30.0, log: true}\n\
  \  locomotion.q_weights[5]: {low: 10.0, high: 150.0, log: true}\n  locomotion.q_weights[9]:\
  \ {low: 3.0, high: 30.0, log: true}\n  locomotion.q_weights[10]: {low: 3.0, high:\
  \ 30.0, log: true}\n  locomotion.gait_period: {choices: [0.35, 0.4, 0.45]}\n  locomotion.mu:\
  \ {low: 0.25, high: 0.6}\n  locomotion.touchdown_speed: {low: 0.1, high: 0.6}\n\
  \  locomotion.late_contact_phase: {low: 0.1, high: 0.5}\n  locomotion.r_weight:\
  \ {low: 1.0e-6, high: 1.0e-4, log: true}\n"
scenarios:
- field_payload_1kg
- stand_push
- corridor_door
train_seeds:
- 0
- 1
- 2
heldout_seeds:
- 100
- 101
- 102
sampler: tpe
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
  locomotion.q_weights[2]: 16.803304413070233
  locomotion.q_weights[5]: 25.84038030511988
  locomotion.q_weights[9]: 9.171547857687472
  locomotion.q_weights[10]: 11.380220264139888
  locomotion.gait_period: 0.4
  locomotion.mu: 0.4
  locomotion.touchdown_speed: 0.3
  locomotion.late_contact_phase: 0.25
  locomotion.r_weight: 1.0e-05
- locomotion.raibert_k: 0.1156453048790104
  locomotion.step_height: 0.05004401083819928
  locomotion.disturbance_tau: 1.4615383893654772
  locomotion.terminal_weight: 1.0169070998196355
  locomotion.q_weights[2]: 23.07715538627025
  locomotion.q_weights[5]: 21.989100470894414
  locomotion.q_weights[9]: 4.791365343505882
  locomotion.q_weights[10]: 9.273733536076161
  locomotion.gait_period: 0.4
  locomotion.mu: 0.3561821833057208
  locomotion.touchdown_speed: 0.31165545753742413
  locomotion.late_contact_phase: 0.2668768278244721
  locomotion.r_weight: 1.0e-05
- locomotion.raibert_k: 0.13764750906407816
  locomotion.step_height: 0.05000485435058242
  locomotion.disturbance_tau: 1.777698874707054
  locomotion.terminal_weight: 1.9246836853700646
  locomotion.q_weights[2]: 28.01947303069803
  locomotion.q_weights[5]: 36.36800343992791
  locomotion.q_weights[9]: 3.069418447668921
  locomotion.q_weights[10]: 10.141684929225537
  locomotion.gait_period: 0.4
  locomotion.mu: 0.4
  locomotion.touchdown_speed: 0.3
  locomotion.late_contact_phase: 0.25
  locomotion.r_weight: 1.0e-05
objective: target_guarded
