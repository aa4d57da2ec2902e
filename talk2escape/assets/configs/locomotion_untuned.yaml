# The hand-set locomotion parameters that `t2e tune` started from, overlaid on the tuned defaults
# (docs/locomotion.md, "Tuned defaults"): the base configuration of the shipped tuning study, and the gait of
# results measured before the tuned set became the default (CHANGELOG.md says which).
locomotion:
  q_weights: [25.0, 25.0, 10.0, 20.0, 20.0, 50.0, 1.0, 1.0, 1.0, 10.0, 10.0, 5.0]
  terminal_weight: 5.0
  disturbance_tau: 0.5
  body_height: 0.28
  step_height: 0.08
  raibert_k: 0.15
  swing_kd: [60.0, 60.0, 60.0]
