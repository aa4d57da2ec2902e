# Scored scenarios of `t2e tune` (talk2escape/tuning/scenarios.py reads this file; `t2e tune scenarios`
# lists it). Every scenario is a seeded simulation: the seed draws the command scale, the pushes'
# times, directions and forces, and (for `faults`) the fault injector's seed and patch layout.
#
# A scenario's score is sum(weight * metric) over `weights` (a scenario may override single weights);
# lower is better. Metrics (ground truth, MuJoCo): vx/vy/wz_rmse (body-frame velocity vs command, after
# `settle_s` into each segment), fall (0/1; the run stops at the fall), peak_roll/peak_pitch (rad),
# energy_per_m (J of |joint mechanical power| per metre walked, distance floored at 1 m), torque_rms (N m),
# slip_m (horizontal travel of feet in contact, summed over feet), mpc_ms (median MPC build+solve, CPU ms);
# tracker scenarios add time_s (to the last target), final_err_m (mean), missed (targets not reached).
version: 1
weights:
  vx_rmse: 1.0
  vy_rmse: 1.0
  wz_rmse: 0.5
  fall: 10.0
  peak_roll: 0.2
  peak_pitch: 0.2
  energy_per_m: 0.0002
  torque_rms: 0.0
  slip_m: 0.05
  mpc_ms: 0.0
  time_s: 0.01
  final_err_m: 1.0
  missed: 1.0
profiles:
  # the profile of `t2e bench locomotion`: [segment, seconds, [vx, vy, wz]]
  bench:
    - [stand, 2.0, [0.0, 0.0, 0.0]]
    - [forward, 5.0, [0.5, 0.0, 0.0]]
    - [turn, 3.0, [0.0, 0.0, 1.0]]
    - [lateral, 3.0, [0.0, 0.3, 0.0]]
    - [backward, 3.0, [-0.3, 0.0, 0.0]]
    - [stop, 2.0, [0.0, 0.0, 0.0]]
  # the same steps, shorter (7 s): the training profile of `t2e bench mjx-tune`
  short:
    - [stand, 0.5, [0.0, 0.0, 0.0]]
    - [forward, 2.0, [0.5, 0.0, 0.0]]
    - [turn, 1.5, [0.0, 0.0, 1.0]]
    - [lateral, 1.5, [0.0, 0.3, 0.0]]
    - [backward, 1.5, [-0.3, 0.0, 0.0]]
  stand:
    - [stand, 6.0, [0.0, 0.0, 0.0]]
  tiny:
    - [stand, 0.3, [0.0, 0.0, 0.0]]
    - [forward, 1.2, [0.4, 0.0, 0.0]]
scenarios:
  bench:
    description: the bench profile on a grippy floor
    profile: bench
  bench_short:
    description: the short profile (7 s), command scale 0.8-1.0
    profile: short
    command_scale: [0.8, 1.0]
  push:
    description: the bench profile with four 30-60 N pushes of 0.2 s in random directions
    profile: bench
    pushes: {count: 4, force_n: [30.0, 60.0], duration_s: 0.2}
  friction_035:
    description: the bench profile on a mu 0.35 floor (feet too)
    profile: bench
    friction: 0.35
  slip_patch_025:
    description: the bench profile over the field preset's mu 0.25 patches on its path
    profile: bench
    slip_patches: true
  field:
    description: the bench profile under the field fault preset (gyro drift, odometry scale error, patches, slip events, pushes)
    profile: bench
    faults: field
  payload_1kg:
    description: the bench profile with 1 kg more on the trunk (the controller is not told)
    profile: bench
    payload_kg: 1.0
  payload_3kg:
    description: the bench profile with 3 kg more on the trunk (the controller is not told)
    profile: bench
    payload_kg: 3.0
  field_payload_1kg:
    description: the field preset plus 1 kg on the trunk (the shipped tuning target)
    profile: bench
    faults: field
    payload_kg: 1.0
  stand_push:
    description: standing still, three 30-60 N pushes
    profile: stand
    pushes: {count: 3, force_n: [30.0, 60.0], duration_s: 0.2}
  tiny:
    description: "1.5 s (stand, then 0.4 m/s forward), for tests and smoke runs"
    profile: tiny
  goto:
    description: tracker, three random go-to targets 1-2.5 m apart in an open room
    kind: goto
    targets: 3
    timeout_s: 12.0
  corridor_door:
    description: tracker, the corridor route (7.5 m down the corridor, left through a 1.2 m doorway)
    kind: corridor
    timeout_s: 35.0
