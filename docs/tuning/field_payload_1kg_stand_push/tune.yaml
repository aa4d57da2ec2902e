space_yaml: "# An example search space for `t2e tune --space`: any locomotion.* or\
  \ tracker.* field of the run\n# configuration; an element of a tuple field is named\
  \ with [i] (locomotion.q_weights[5] is the yaw\n# weight: roll pitch yaw, x y z,\
  \ wx wy wz, vx vy vz). Per parameter:\n#   {low: A, high: B}            a float\
  \ in [A, B]\n#   {low: A, high: B, log: true} on a log scale\n#   {low: A, high:\
  \ B, int: true} an integer (log works too)\n#   {choices: [a, b, c]}         one\
  \ of the values\nparams:\n  locomotion.raibert_k: {low: 0.05, high: 0.3}\n  locomotion.step_height:\
  \ {low: 0.05, high: 0.12}\n  locomotion.disturbance_tau: {low: 0.1, high: 2.0, log:\
  \ true}\n  locomotion.terminal_weight: {low: 1.0, high: 10.0, log: true}\n  locomotion.q_weights[2]:\
  \ {low: 3.0, high: 30.0, log: true}\n  locomotion.q_weights[5]: {low: 20.0, high:\
  \ 150.0, log: true}\n  locomotion.q_weights[9]: {low: 3.0, high: 30.0, log: true}\n\
  \  locomotion.q_weights[10]: {low: 3.0, high: 30.0, log: true}\n  locomotion.gait_period:\
  \ {choices: [0.35, 0.4, 0.45]}\n"
scenarios:
- field_payload_1kg
- stand_push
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
- locomotion.raibert_k: 0.13764750906407816
  locomotion.step_height: 0.05000485435058242
  locomotion.disturbance_tau: 1.777698874707054
  locomotion.terminal_weight: 1.9246836853700646
  locomotion.q_weights[2]: 28.01947303069803
  locomotion.q_weights[5]: 36.36800343992791
  locomotion.q_weights[9]: 3.069418447668921
  locomotion.q_weights[10]: 10.141684929225537
  locomotion.gait_period: 0.4
- locomotion.raibert_k: 0.13764750906407816
  locomotion.step_height: 0.05000485435058242
  locomotion.disturbance_tau: 1.777698874707054
  locomotion.terminal_weight: 1.9246836853700646
  locomotion.q_weights[2]: 28.01947303069803
  locomotion.q_weights[5]: 36.36800343992791
  locomotion.q_weights[9]: 10.0
  locomotion.q_weights[10]: 10.141684929225537
  locomotion.gait_period: 0.4
