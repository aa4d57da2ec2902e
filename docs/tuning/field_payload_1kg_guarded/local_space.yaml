# A local search around the second study's best (../field_payload_1kg_stand_push/best.yaml: held-out
# field_payload_1kg -19.1 %, corridor_door +2.4 %, nothing else worse): each range is centred on that
# point (geometrically for the log ranges), so CMA-ES starts there; gait_period stays at its 0.4.
params:
  locomotion.raibert_k: {low: 0.03, high: 0.085}
  locomotion.step_height: {low: 0.042, high: 0.062}
  locomotion.disturbance_tau: {low: 0.056, high: 0.224, log: true}
  locomotion.terminal_weight: {low: 0.96, high: 2.17, log: true}
  locomotion.q_weights[2]: {low: 11.2, high: 25.2, log: true}
  locomotion.q_weights[5]: {low: 17.2, high: 38.8, log: true}
  locomotion.q_weights[9]: {low: 6.1, high: 13.8, log: true}
  locomotion.q_weights[10]: {low: 7.6, high: 17.1, log: true}
  locomotion.mu: {low: 0.3, high: 0.5}
  locomotion.touchdown_speed: {low: 0.2, high: 0.4}
