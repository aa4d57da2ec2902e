# The locomotion defaults before issue 15's tuned set (2026-12-20, docs/locomotion.md "Shipped result"): for
# reproducing results measured before then with the defaults of their day (issue 13's campaigns of 2026-12-20
# included).
locomotion:
  q_weights: [25.0, 25.0, 10.0, 20.0, 20.0, 50.0, 1.0, 1.0, 1.0, 10.0, 10.0, 5.0]
  terminal_weight: 5.0
  disturbance_tau: 0.5
  body_height: 0.28
  step_height: 0.08
  raibert_k: 0.15
  swing_kd: [60.0, 60.0, 60.0]
