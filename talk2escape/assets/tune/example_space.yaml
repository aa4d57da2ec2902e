# An example search space for `t2e tune --space`: any locomotion.* or tracker.* field of the run
# configuration; an element of a tuple field is named with [i] (locomotion.q_weights[5] is the yaw
# weight: roll pitch yaw, x y z, wx wy wz, vx vy vz). Per parameter:
#   {low: A, high: B}            a float in [A, B]
#   {low: A, high: B, log: true} on a log scale
#   {low: A, high: B, int: true} an integer (log works too)
#   {choices: [a, b, c]}         one of the values
params:
  locomotion.raibert_k: {low: 0.05, high: 0.3}
  locomotion.step_height: {low: 0.05, high: 0.12}
  locomotion.disturbance_tau: {low: 0.1, high: 2.0, log: true}
  locomotion.terminal_weight: {low: 1.0, high: 10.0, log: true}
  locomotion.q_weights[2]: {low: 3.0, high: 30.0, log: true}
  locomotion.q_weights[5]: {low: 20.0, high: 150.0, log: true}
  locomotion.q_weights[9]: {low: 3.0, high: 30.0, log: true}
  locomotion.q_weights[10]: {low: 3.0, high: 30.0, log: true}
  locomotion.gait_period: {choices: [0.35, 0.4, 0.45]}
