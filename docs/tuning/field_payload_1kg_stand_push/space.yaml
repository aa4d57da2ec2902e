# The example space (talk2escape/assets/tune/example_space.yaml) plus three fields that act on the foot
# slip and the touchdown, the largest terms of field_payload_1kg's score after the first two studies
# (slip 0.05 x ~1.65 m, energy 0.0002 x ~215 J/m): the MPC's friction coefficient, the touchdown
# reach speed and the stance phase after which a late foot counts as loaded.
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
  locomotion.mu: {low: 0.25, high: 0.6}
  locomotion.touchdown_speed: {low: 0.1, high: 0.6}
  locomotion.late_contact_phase: {low: 0.1, high: 0.5}
