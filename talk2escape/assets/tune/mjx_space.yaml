# A search space for `t2e tune --backend mjx`: only locomotion.* fields the JAX controller has
# (control/jax_locomotion.LocoParams; q_weights[i] elements too). The population search's six.
params:
  locomotion.raibert_k: {low: 0.05, high: 0.35}
  locomotion.step_height: {low: 0.05, high: 0.12}
  locomotion.disturbance_tau: {low: 0.1, high: 2.0, log: true}
  locomotion.terminal_weight: {low: 1.0, high: 10.0, log: true}
  locomotion.late_contact_phase: {low: 0.1, high: 0.5}
  locomotion.touchdown_speed: {low: 0.1, high: 0.6}
