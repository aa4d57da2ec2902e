# The third study's space: the 12 fields of ../field_payload_1kg_stand_push/space.yaml with the bounds the
# earlier bests sat on widened (step_height 0.05, raibert_k 0.058, disturbance_tau 0.11, terminal_weight
# 1.45 and q_weights[5] 25.8 were at or next to their lower bounds), plus the MPC's force weight.
params:
  locomotion.raibert_k: {low: 0.0, high: 0.3}
  locomotion.step_height: {low: 0.03, high: 0.10}
  locomotion.disturbance_tau: {low: 0.03, high: 2.0, log: true}
  locomotion.terminal_weight: {low: 0.3, high: 10.0, log: true}
  locomotion.q_weights[2]: {low: 3.0, high: 30.0, log: true}
  locomotion.q_weights[5]: {low: 10.0, high: 150.0, log: true}
  locomotion.q_weights[9]: {low: 3.0, high: 30.0, log: true}
  locomotion.q_weights[10]: {low: 3.0, high: 30.0, log: true}
  locomotion.gait_period: {choices: [0.35, 0.4, 0.45]}
  locomotion.mu: {low: 0.25, high: 0.6}
  locomotion.touchdown_speed: {low: 0.1, high: 0.6}
  locomotion.late_contact_phase: {low: 0.1, high: 0.5}
  locomotion.r_weight: {low: 1.0e-6, high: 1.0e-4, log: true}
