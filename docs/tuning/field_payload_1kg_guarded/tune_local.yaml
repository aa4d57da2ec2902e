space_yaml: "# A local search around the second study's best (../field_payload_1kg_stand_push/best.yaml:\
  \ held-out\n# field_payload_1kg -19.1 %, corridor_door +2.4 %, nothing else worse):\
  \ each range is centred on that\n# point (geometrically for the log ranges), so\
  \ CMA-ES starts there; gait_period stays at its 0.4.\nparams:\n  locomotion.raibert_k:\
  \ {low: 0.03, high: 0.085}\n  locomotion.step_height: {low: 0.042, high: 0.062}\n\
  \  locomotion.disturbance_tau: {low: 0.056, high: 0.224, log: true}\n  locomotion.terminal_weight:\
  \ {low: 0.96, high: 2.17, log: true}\n  locomotion.q_weights[2]: {low: 11.2, high:\
  \ 25.2, log: true}\n  locomotion.q_weights[5]: {low: 17.2, high: 38.8, log: true}\n\
  \  locomotion.q_weights[9]: {low: 6.1, high: 13.8, log: true}\n  locomotion.q_weights[10]:\
  \ {low: 7.6, high: 17.1, log: true}\n  locomotion.mu: {low: 0.3, high: 0.5}\n  locomotion.touchdown_speed:\
  \ {low: 0.2, high: 0.4}\n"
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
sampler: cmaes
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
  locomotion.mu: 0.4
  locomotion.touchdown_speed: 0.3
objective: target_guarded
