"""Compiled 500 Hz kernels: the Go2 leg kinematics and leg gravity in closed form (numba).

The legs are three revolute joints each: hip about x at the hip origin, thigh about y at
``THIGH_OFFSET`` outboard, calf about y at ``THIGH_LENGTH`` below it, the foot sphere centre
``(FOOT_OFFSET_X, 0, -CALF_LENGTH)`` in the calf frame. With ``Rx(a)`` the hip rotation, every point
of the leg is ``hip + Rx(a) w`` where ``w`` lies in the thigh plane, so positions, Jacobians and the
gradient of the legs' potential energy are a few sines and cosines. ``tests/test_kernels.py`` checks
them against Pinocchio's model of the same robot (``control/kinematics.py``), which stays the
reference for everything that is not a 500 Hz tick.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from talk2escape.robot import go2

HIP_ORIGINS, SIDES = go2.LEG_HIP_ORIGINS, go2.LEG_SIDES
COM_HIP, COM_THIGH, COM_CALF = go2.LEG_COM_HIP, go2.LEG_COM_THIGH, go2.LEG_COM_CALF
LINK_MASSES = np.array([go2.HIP_MASS, go2.THIGH_MASS, go2.CALF_MASS])
LEG_LENGTHS = np.array([go2.THIGH_OFFSET, go2.THIGH_LENGTH, go2.CALF_LENGTH, go2.FOOT_OFFSET_X])


@njit(cache=True)
def leg_kinematics(q, dq, hip, side, lengths, pos, vel, jac):
    """Foot positions, velocities ``J dq`` and Jacobians (base frame, Unitree order) into ``pos``
    (4, 3), ``vel`` (4, 3) and ``jac`` (4, 3, 3)."""
    d, l1, l2, fx = lengths[0], lengths[1], lengths[2], lengths[3]
    for i in range(4):
        a, b, c = q[3 * i], q[3 * i + 1], q[3 * i + 2]
        ca, sa = math.cos(a), math.sin(a)
        cb, sb = math.cos(b), math.sin(b)
        cbc, sbc = math.cos(b + c), math.sin(b + c)
        # the foot in the thigh plane (before the hip rotation) and its derivatives in b and c
        wx = fx * cbc - l2 * sbc
        wz = -fx * sbc - l2 * cbc
        vx = -l1 * sb + wx
        vy = side[i] * d
        vz = -l1 * cb + wz
        pos[i, 0] = hip[i, 0] + vx
        pos[i, 1] = hip[i, 1] + ca * vy - sa * vz
        pos[i, 2] = hip[i, 2] + sa * vy + ca * vz
        # d/da: Rx'(a) v; d/db: Rx(a) (vz, 0, -vx); d/dc: Rx(a) (wz, 0, -wx)
        jac[i, 0, 0] = 0.0
        jac[i, 1, 0] = -sa * vy - ca * vz
        jac[i, 2, 0] = ca * vy - sa * vz
        jac[i, 0, 1] = vz
        jac[i, 1, 1] = sa * vx
        jac[i, 2, 1] = -ca * vx
        jac[i, 0, 2] = wz
        jac[i, 1, 2] = sa * wx
        jac[i, 2, 2] = -ca * wx
        for r in range(3):
            vel[i, r] = jac[i, r, 0] * dq[3 * i] + jac[i, r, 1] * dq[3 * i + 1] + jac[i, r, 2] * dq[3 * i + 2]


@njit(cache=True)
def leg_gravity(q, g, side, lengths, com_hip, com_thigh, com_calf, masses, tau):
    """Joint torques (12,) that hold each leg's own weight, ``g`` the gravity vector in the base frame:
    the gradient of the legs' potential energy ``-sum_k m_k c_k . g``, into ``tau``."""
    d, l1 = lengths[0], lengths[1]
    m0, m1, m2 = masses[0], masses[1], masses[2]
    for i in range(4):
        a, b, c = q[3 * i], q[3 * i + 1], q[3 * i + 2]
        ca, sa = math.cos(a), math.sin(a)
        cb, sb = math.cos(b), math.sin(b)
        cbc, sbc = math.cos(b + c), math.sin(b + c)
        # mass-weighted CoM sum in the thigh plane (hip link: its CoM is in the hip frame already)
        tx, ty, tz = com_thigh[i, 0], com_thigh[i, 1], com_thigh[i, 2]
        kx, ky, kz = com_calf[i, 0], com_calf[i, 1], com_calf[i, 2]
        # thigh CoM: (0, s d, 0) + Ry(b) t; calf CoM: (0, s d, 0) + Ry(b) (0, 0, -l1) + Ry(b + c) k
        thigh_x, thigh_y, thigh_z = cb * tx + sb * tz, side[i] * d + ty, -sb * tx + cb * tz
        calf_x = -l1 * sb + cbc * kx + sbc * kz
        calf_y = side[i] * d + ky
        calf_z = -l1 * cb - sbc * kx + cbc * kz
        wx = m0 * com_hip[i, 0] + m1 * thigh_x + m2 * calf_x
        wy = m0 * com_hip[i, 1] + m1 * thigh_y + m2 * calf_y
        wz = m0 * com_hip[i, 2] + m1 * thigh_z + m2 * calf_z
        # d/db of the weighted sum (the hip link does not move with b), d/dc (the calf only)
        dcx = m2 * (-sbc * kx + cbc * kz)
        dcz = m2 * (-cbc * kx - sbc * kz)
        dbx = m1 * (-sb * tx + cb * tz) + m2 * (-l1 * cb) + dcx
        dbz = m1 * (-cb * tx - sb * tz) + m2 * (l1 * sb) + dcz
        # rotated by Rx(a): d/da is Rx'(a) w; the others Rx(a) applied to (dx, 0, dz)
        ga = (-sa * wy - ca * wz) * g[1] + (ca * wy - sa * wz) * g[2]
        gb = dbx * g[0] - sa * dbz * g[1] + ca * dbz * g[2]
        gc = dcx * g[0] - sa * dcz * g[1] + ca * dcz * g[2]
        tau[3 * i] = -ga
        tau[3 * i + 1] = -gb
        tau[3 * i + 2] = -gc


@njit(cache=True)
def quat_to_mat(quat, R):
    """World <- body rotation of a (w, x, y, z) quaternion (normalised first), into ``R`` (3, 3)."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    n = (w * w + x * x + y * y + z * z) ** 0.5
    w, x, y, z = w / n, x / n, y / n, z / n
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def kalman_step(quat, gyro, accel, contact, foot_pos, foot_vel, imu_pos, gravity, ground_z, slip_gate,
                initialize, A, bvec, H, q_tab, r_tab, x, P, Kt, y, slipping, R, feet_rel, vel_prior,
                foot_vel_world, status, freeze_tol, pos, vel, rpy):
    """One step of the leg/IMU Kalman filter of ``control/estimation.py`` (three 6-state filters, one
    per axis; x and y share covariance block 0, z has block 1), in place on ``x`` (3, 6), ``P``
    (2, 6, 6) and the gain ``Kt`` (2, 12, 6).

    ``status`` (int64 array): [contact/slip code, ticks with that code, frozen (0/1), covariance
    steps]; the gain is reused (frozen) once it changed less than ``freeze_tol`` with an unchanged
    code, until the code changes. ``slip_gate <= 0`` keeps the given ``slipping``. The estimate goes to
    ``pos``, ``vel`` (world) and ``rpy`` (roll, pitch, yaw of ``R``)."""
    quat_to_mat(quat, R)
    for i in range(4):
        for a in range(3):
            feet_rel[i, a] = R[a, 0] * foot_pos[i, 0] + R[a, 1] * foot_pos[i, 1] + R[a, 2] * foot_pos[i, 2]
    if initialize:  # start over the feet: height from the lowest foot, horizontal position kept
        low = feet_rel[0, 2]
        for i in range(1, 4):
            low = min(low, feet_rel[i, 2])
        x[2, 0] = ground_z - low
        for a in range(3):
            x[a, 1] = 0.0
            for i in range(4):
                x[a, 2 + i] = x[a, 0] + feet_rel[i, a]
    # ---- predict with the IMU specific force (rotated to the world, gravity added back); the IMU sits
    # off the base origin: remove the centripetal term w x (w x r_imu)
    w0, w1, w2 = gyro[0], gyro[1], gyro[2]
    r0, r1, r2 = imu_pos[0], imu_pos[1], imu_pos[2]
    c0, c1, c2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0
    f0 = accel[0] - (w1 * c2 - w2 * c1)
    f1 = accel[1] - (w2 * c0 - w0 * c2)
    f2 = accel[2] - (w0 * c1 - w1 * c0)
    xp = np.empty((3, 6))
    for a in range(3):
        acc = R[a, 0] * f0 + R[a, 1] * f1 + R[a, 2] * f2
        if a == 2:
            acc -= gravity
        for j in range(6):
            s = 0.0
            for k in range(6):
                s += A[j, k] * x[a, k]
            xp[a, j] = s + acc * bvec[j]
    # ---- measurements per axis: R r_i, R (J dq + w x r_i) (ground-height rows stay as set up)
    for i in range(4):
        px, py, pz = foot_pos[i, 0], foot_pos[i, 1], foot_pos[i, 2]
        ux = foot_vel[i, 0] + (w1 * pz - w2 * py)
        uy = foot_vel[i, 1] + (w2 * px - w0 * pz)
        uz = foot_vel[i, 2] + (w0 * py - w1 * px)
        for a in range(3):
            y[a, i] = feet_rel[i, a]
            y[a, 4 + i] = R[a, 0] * ux + R[a, 1] * uy + R[a, 2] * uz
    # slip gate: a stance foot moving faster than slip_gate over the ground, judged with the
    # IMU-propagated base velocity (not yet pulled toward the feet), is slipping
    for a in range(3):
        vel_prior[a] = xp[a, 1]
    gate2 = slip_gate * slip_gate
    code = 0
    for i in range(4):
        for a in range(3):
            foot_vel_world[i, a] = y[a, 4 + i] + vel_prior[a]
        if slip_gate > 0.0:
            vx, vy = foot_vel_world[i, 0], foot_vel_world[i, 1]
            slipping[i] = contact[i] and vx * vx + vy * vy > gate2
        if contact[i]:
            code += 1 << i
        if slipping[i]:
            code += 16 << i
    if code != status[0]:
        status[0], status[1], status[2] = code, 0, 0
    status[1] += 1
    if status[2] == 0:
        change0 = 0.0
        for blk in range(2):
            # P = A P A^T + Q
            AP = A @ P[blk]
            Pn = AP @ A.T
            for j in range(6):
                Pn[j, j] += q_tab[code, j]
            HP = H @ Pn  # (12, 6)
            S = HP @ H.T
            for j in range(12):
                S[j, j] += r_tab[code, blk, j]
            K = np.linalg.solve(S, HP)  # S^-1 H P
            Pn -= HP.T @ K
            if (status[3] + 1) % 64 == 0:
                Pn = 0.5 * (Pn + Pn.T)
            change = 0.0
            for j in range(12):
                for k in range(6):
                    change = max(change, abs(K[j, k] - Kt[blk, j, k]))
                    Kt[blk, j, k] = K[j, k]
            P[blk] = Pn
            if blk == 0:
                change0 = change
            else:
                change = max(change, change0)
        status[3] += 1
        # steady state: with the contact pattern unchanged the gain converges; reuse it until it changes
        if freeze_tol > 0.0 and status[1] >= 8 and change < freeze_tol:
            status[2] = 1
    innov = np.empty(12)
    for a in range(3):
        blk = 0 if a < 2 else 1
        for j in range(12):
            s = 0.0
            for k in range(6):
                s += H[j, k] * xp[a, k]
            innov[j] = y[a, j] - s
        for k in range(6):
            s = xp[a, k]
            for j in range(12):
                s += innov[j] * Kt[blk, j, k]
            x[a, k] = s
        pos[a], vel[a] = x[a, 0], x[a, 1]
    rpy[0] = math.atan2(R[2, 1], R[2, 2])
    rpy[1] = -math.asin(min(1.0, max(-1.0, R[2, 0])))
    rpy[2] = math.atan2(R[1, 0], R[0, 0])


@njit(cache=True)
def _swing_point(start, target, s, duration, height, p, v):
    """The minimum-jerk swing of control/gait.py (``swing_point``) for one leg, into ``p``, ``v`` (3,)."""
    s = min(1.0, max(0.0, s))
    b = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    db = 30.0 * s * s * (1.0 - s) ** 2 / duration
    apex = max(start[2], target[2]) + height
    if s < 0.5:
        u, z0, z1 = 2.0 * s, start[2], apex
    else:
        u, z0, z1 = 2.0 * s - 1.0, apex, target[2]
    bz = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
    dbz = 60.0 * u * u * (1.0 - u) ** 2 / duration
    for j in range(2):
        p[j] = start[j] + (target[j] - start[j]) * b
        v[j] = (target[j] - start[j]) * db
    p[2] = z0 + (z1 - z0) * bz
    v[2] = (z1 - z0) * dbz


@njit(cache=True)
def leg_torques(q, dq, R, pos, vel, omega, foot_pos, foot_vel, jac, contact, loaded, feet_w, targets, swing_start,
                swing_s, swing_time, step_height, touchdown_speed, forces, swing_kp, swing_kd, joint_damping,
                damping_comp, friction_comp, torque_limits, stance_kd, gravity, mass, side, lengths, com_hip, com_thigh,
                com_calf, masses, tau, kd_out, dq_out, swing_force, swing_error, swing_effort, applied_accel):
    """The balance mode's joint torques (control/locomotion.py): every leg's gravity, stance legs
    ``-J^T R^T f`` with the MPC force ``f``, swing legs a Cartesian PD along the minimum-jerk swing (a
    late foot holds its foothold and reaches down), the joint-space part of the swing damping on the
    motor boards (``joint_damping``), friction feed-forward, motor limits. Writes ``tau``, ``kd_out``,
    ``dq_out`` (12,), the swing feedback forces (x, y), tracking errors and efforts, the trunk
    acceleration the stance forces explain; ``targets`` of stance feet become their footholds.
    Returns whether the board damping is in use (then ``dq_out`` is its velocity target)."""
    gb = np.empty(3)
    for j in range(3):
        gb[j] = -gravity * R[2, j]  # g in the base frame = R^T (0, 0, -g)
    leg_gravity(q, gb, side, lengths, com_hip, com_thigh, com_calf, masses, tau)
    F = np.empty((4, 3))
    for i in range(4):
        for j in range(3):
            F[i, j] = -(forces[i, 0] * R[0, j] + forces[i, 1] * R[1, j] + forces[i, 2] * R[2, j])
    any_swing = False
    for i in range(4):
        if contact[i] and loaded[i]:
            for j in range(3):
                targets[i, j] = feet_w[i, j]  # a late foot holds the last known foothold
        else:
            any_swing = True
    pb = np.zeros((4, 3))
    vb = np.zeros((4, 3))
    pt = np.empty(3)
    vt = np.empty(3)
    w0, w1, w2 = omega[0], omega[1], omega[2]
    if any_swing:
        for i in range(4):
            if contact[i] and loaded[i]:
                continue
            late = contact[i] and not loaded[i]
            if late:  # hold the foothold in x/y and keep reaching down at touchdown_speed
                pt[0], pt[1], pt[2] = targets[i, 0], targets[i, 1], feet_w[i, 2]
                vt[0], vt[1], vt[2] = 0.0, 0.0, -touchdown_speed
            else:
                _swing_point(swing_start[i], targets[i], swing_s[i], swing_time, step_height, pt, vt)
            for j in range(3):
                pb[i, j] = (pt[0] - pos[0]) * R[0, j] + (pt[1] - pos[1]) * R[1, j] + (pt[2] - pos[2]) * R[2, j]
            # the foot velocity relative to the rotating base: R^T (v - v_base) - omega x p
            cx = w1 * pb[i, 2] - w2 * pb[i, 1]
            cy = w2 * pb[i, 0] - w0 * pb[i, 2]
            cz = w0 * pb[i, 1] - w1 * pb[i, 0]
            for j in range(3):
                vb[i, j] = (vt[0] - vel[0]) * R[0, j] + (vt[1] - vel[1]) * R[1, j] + (vt[2] - vel[2]) * R[2, j]
            vb[i, 0] -= cx
            vb[i, 1] -= cy
            vb[i, 2] -= cz
            for j in range(3):
                F[i, j] = swing_kp[j] * (pb[i, j] - foot_pos[i, j]) + swing_kd[j] * (vb[i, j] - foot_vel[i, j])
            swing_force[i, 0], swing_force[i, 1] = F[i, 0], F[i, 1]
            # the feedback force beyond the model, horizontal: what the leg-contact check watches
            if late:
                swing_error[i], swing_effort[i] = 0.0, 0.0
            else:
                swing_error[i] = math.hypot(pb[i, 0] - foot_pos[i, 0], pb[i, 1] - foot_pos[i, 1])
                swing_effort[i] = math.hypot(F[i, 0], F[i, 1])
        for i in range(4):
            if contact[i] and loaded[i]:
                swing_error[i], swing_effort[i] = 0.0, 0.0
    else:
        for i in range(4):
            swing_effort[i] = 0.0
    board = False
    for k in range(12):
        dq_out[k] = 0.0
    board_kd = np.zeros(12)
    if joint_damping and any_swing:
        # J^T Kd (v_des - J dq) = K (dq_des - dq) with K = J^T Kd J: its diagonal runs on the motor
        # boards with the freshest encoder velocity, the rest stays in the torque
        board = True
        for i in range(4):
            if contact[i] and loaded[i]:
                continue
            J = jac[i]
            det = (J[0, 0] * (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]) - J[0, 1] * (J[1, 0] * J[2, 2] - J[1, 2] * J[2, 0])
                   + J[0, 2] * (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]))
            if det == 0.0:
                continue  # singular leg: keep the Cartesian damping in the torque
            dq_des = np.linalg.solve(J, vb[i])
            K = J.T @ (swing_kd.reshape(3, 1) * J)
            for j in range(3):
                F[i, j] = swing_kp[j] * (pb[i, j] - foot_pos[i, j])
            for r in range(3):
                off = 0.0
                for c in range(3):
                    if c != r:
                        off += K[r, c] * (dq_des[c] - dq[3 * i + c])
                tau[3 * i + r] += off
                board_kd[3 * i + r] = K[r, r]
                dq_out[3 * i + r] = dq_des[r]
    for i in range(4):
        for j in range(3):
            tau[3 * i + j] += jac[i, 0, j] * F[i, 0] + jac[i, 1, j] * F[i, 1] + jac[i, 2, j] * F[i, 2]
    for k in range(12):
        t = tau[k] + damping_comp * dq[k] + friction_comp * math.tanh(dq[k] * 20.0)
        tau[k] = min(max(t, -torque_limits[k]), torque_limits[k])
    fx = fy = fz = 0.0
    for i in range(4):
        if contact[i] and loaded[i]:
            fx += forces[i, 0]
            fy += forces[i, 1]
            fz += forces[i, 2]
    applied_accel[0], applied_accel[1], applied_accel[2] = fx / mass, fy / mass, fz / mass - gravity
    for i in range(4):
        kd_leg = stance_kd if (stance_kd > 0.0 and contact[i] and loaded[i]) else 0.0
        for j in range(3):
            kd_out[3 * i + j] = kd_leg + board_kd[3 * i + j]
    return board


@njit(cache=True)
def mpc_references(rpy, yaw, pos, vel, omega_world, yaw_des, p_des, vx, vy, wz, h, body_height, orientation_offset,
                   com_b, ground_z, stance_time, nominal_xy, feet_w, targets, sched, contact_now, loaded, x0, x_ref,
                   r_feet):
    """The MPC's inputs for one cycle (control/locomotion.py ``_run_mpc``): the state ``x0`` (12,), the
    reference ``x_ref`` (N, 12) along the commanded velocity rotating at ``wz``, and the CoM -> foot
    lever arms ``r_feet`` (N, 4, 3) at each step: a foot that stays in stance where it stands, a swing
    foot at its foothold, a foot that lands again later under its hip, half a stance of travel ahead.
    ``sched`` (N, 4) is the stance schedule; its first row is AND-ed with ``loaded`` in place."""
    N = x_ref.shape[0]
    x0[0], x0[1], x0[2] = rpy[0], rpy[1], yaw
    for a in range(3):
        x0[3 + a] = pos[a]
        x0[6 + a] = omega_world[a]
        x0[9 + a] = vel[a]
    vxw = np.empty(N)
    vyw = np.empty(N)
    for k in range(N):
        ys = yaw_des + wz * h * k
        vxw[k] = math.cos(ys) * vx - math.sin(ys) * vy
        vyw[k] = math.sin(ys) * vx + math.cos(ys) * vy
    cx = cy = 0.0
    px = pos[0]
    py = pos[1]
    stance_run = np.empty(4, np.bool_)
    for j in range(4):
        stance_run[j] = contact_now[j]
    for k in range(N):
        yaw_ref = yaw_des + wz * h * (k + 1)
        cx += vxw[k]
        cy += vyw[k]
        for a in range(12):
            x_ref[k, a] = 0.0
        x_ref[k, 0] = orientation_offset[0]
        x_ref[k, 1] = orientation_offset[1]
        x_ref[k, 2] = yaw_ref + orientation_offset[2]
        x_ref[k, 3] = p_des[0] + cx * h
        x_ref[k, 4] = p_des[1] + cy * h
        x_ref[k, 5] = body_height
        x_ref[k, 8] = wz
        x_ref[k, 9] = vxw[k + 1] if k + 1 < N else vxw[N - 1]
        x_ref[k, 10] = vyw[k + 1] if k + 1 < N else vyw[N - 1]
        # the base at step k along the commanded motion from where it is now (not from p_des)
        if k > 0:
            px += vxw[k - 1] * h
            py += vyw[k - 1] * h
        pz = pos[2] if k == 0 else body_height
        yaw_k = yaw if k == 0 else yaw_des + wz * h * k
        c, s = math.cos(yaw_k), math.sin(yaw_k)
        comx = px + c * com_b[0] - s * com_b[1]
        comy = py + s * com_b[0] + c * com_b[1]
        comz = pz + com_b[2]
        for j in range(4):
            stance_run[j] = stance_run[j] and sched[k, j]
            if stance_run[j]:
                fx, fy, fz = feet_w[j, 0], feet_w[j, 1], feet_w[j, 2]
            elif not contact_now[j]:
                fx, fy, fz = targets[j, 0], targets[j, 1], targets[j, 2]
            else:
                fx = px + c * nominal_xy[j, 0] - s * nominal_xy[j, 1] + 0.5 * stance_time * vxw[k]
                fy = py + s * nominal_xy[j, 0] + c * nominal_xy[j, 1] + 0.5 * stance_time * vyw[k]
                fz = ground_z
            r_feet[k, j, 0] = fx - comx
            r_feet[k, j, 1] = fy - comy
            r_feet[k, j, 2] = fz - comz
    for j in range(4):
        sched[0, j] = sched[0, j] and loaded[j]


@njit(cache=True)
def gait_phases(phase, offsets, duty, contact, stance_s, swing_s):
    """Each leg's planned stance flag and its progress through stance or swing at master ``phase``."""
    for i in range(4):
        p = (phase + offsets[i]) % 1.0
        c = p < duty
        contact[i] = c
        stance_s[i] = p / duty if c else 0.0
        swing_s[i] = 0.0 if c else (p - duty) / (1.0 - duty)


@njit(cache=True)
def balance_references(contact, measured, stance_s, late_phase, prev_contact, prev_loaded, yaw, vx, vy, wz, dt,
                       p_des, pos, max_pos_error, yaw_des, max_yaw_error, feet_rel, feet_w, swing_start,
                       swing_active, disturbance_tau, disturbance_max, vel, prev_vel, have_prev_vel, applied_accel,
                       accel_bias, loaded, v_des):
    """The balance mode's bookkeeping between the gait clock and the MPC (control/locomotion.py):
    which planned stance feet carry load (a late foot does not until it touches down or is well into
    its stance), the world-frame desired velocity ``v_des`` and the integrated desired position and yaw
    (clamped near the estimate), the feet in the world, where each swing started, and the disturbance
    observer's unmodelled trunk acceleration. Updates the arrays in place; returns the new desired yaw
    and whether a contact event (liftoff, touchdown, a foot taking load) calls for an MPC solve now."""
    event = False
    for i in range(4):
        loaded_i = contact[i] and (measured[i] or stance_s[i] > late_phase)
        if (prev_contact[i] and not contact[i]) or (contact[i] and not prev_contact[i]):
            event = True  # liftoff or touchdown
        if loaded_i and not prev_loaded[i]:
            event = True  # a foot takes load
        liftoff = prev_contact[i] and not contact[i]
        swinging = not contact[i]
        new_swing = liftoff or (swinging and not swing_active[i])
        for a in range(3):
            feet_w[i, a] = pos[a] + feet_rel[i, a]
            if new_swing:
                swing_start[i, a] = feet_w[i, a]
        swing_active[i] = (swing_active[i] or new_swing) and swinging
        loaded[i] = loaded_i
        prev_loaded[i] = loaded_i
        prev_contact[i] = contact[i]
    cy, sy = math.cos(yaw), math.sin(yaw)
    v_des[0], v_des[1], v_des[2] = cy * vx - sy * vy, sy * vx + cy * vy, 0.0
    # integrated desired position / yaw, clamped near the estimate (an integral action on velocity)
    p_des[0] += v_des[0] * dt
    p_des[1] += v_des[1] * dt
    ex, ey = p_des[0] - pos[0], p_des[1] - pos[1]
    n = math.hypot(ex, ey)
    if n > max_pos_error:
        k = max_pos_error / n
        p_des[0], p_des[1] = pos[0] + ex * k, pos[1] + ey * k
    yaw_des += wz * dt
    yaw_des = yaw + min(max_yaw_error, max(-max_yaw_error, yaw_des - yaw))
    # disturbance observer: measured trunk acceleration minus what the applied forces explain
    if disturbance_tau > 0.0:
        if have_prev_vel:
            alpha = dt / disturbance_tau
            for a in range(3):
                b = accel_bias[a] + alpha * ((vel[a] - prev_vel[a]) / dt - applied_accel[a] - accel_bias[a])
                accel_bias[a] = max(min(b, disturbance_max), -disturbance_max)
        for a in range(3):
            prev_vel[a] = vel[a]
    return yaw_des, event
