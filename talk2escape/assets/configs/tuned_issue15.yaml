# Issue 15's tuned locomotion set (docs/locomotion.md, "Shipped result"): study 1's MPC weights and gait with
# swing damping 120 N s/m on x and z and the trunk at 0.31 m. On the held-out seeds every scored scenario is
# better than the defaults (field + 1 kg -29.8 %). Not the default yet: with it `t2e deploy`'s stand-up gate
# times out in the DDS-bridge tests (docs/locomotion.md says what was seen). Use: t2e run/bench -c THIS_FILE.
locomotion:
  q_weights:
  - 25.0
  - 25.0
  - 16.803304413070233
  - 20.0
  - 20.0
  - 25.84038030511988
  - 1.0
  - 1.0
  - 1.0
  - 9.171547857687472
  - 11.380220264139888
  - 5.0
  terminal_weight: 1.445645365751208
  disturbance_tau: 0.11188034364354048
  body_height: 0.31
  step_height: 0.052158290188755396
  raibert_k: 0.05772347377428189
  swing_kd:
  - 120.0
  - 60.0
  - 120.0
