"""Convex model-predictive control of the trunk (Di Carlo et al., "Dynamic Locomotion in the MIT Cheetah 3
Through Convex Model-Predictive Control", IROS 2018), solved with OSQP.

Model: one rigid body, state ``x = [roll, pitch, yaw, p, omega_world, v]`` (12), inputs the twelve
ground-reaction forces (world frame, Unitree foot order FR, FL, RR, RL). Linearised about the
reference yaw of each horizon step (roll, pitch small)::

    d/dt Theta = Rz(yaw)^T omega
    d/dt p     = v
    d/dt omega = I_w^-1 sum_i r_i x f_i,   I_w = Rz I_b Rz^T
    d/dt v     = sum_i f_i / m + g

discretised with forward Euler at ``dt``. The QP is *sparse*: the decision vector is
``[x_1 .. x_N, u_0 .. u_{N-1}]``, the dynamics are equality rows. The cost Hessian is constant;
only the dynamics values (yaw, foot lever arms), the linear cost (reference) and the bounds
(initial state, contact schedule) change, so the sparsity pattern never changes and every cycle
is an in-place ``update(q=, l=, u=, Ax=)`` of a solver that was set up once, warm-started from the
previous solution.

Constraints per foot and step: friction pyramid ``|fx|, |fy| <= mu fz`` and ``0 <= fz <= fz_max``
for a stance foot, ``fz = 0`` (hence ``f = 0``) for a swing foot.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
import osqp
import scipy.sparse as sp
from numba import njit

NX = 12
NU = 12
GRAVITY = 9.81


@njit(cache=True)
def _cycle_data(x0, x_ref, r_feet, contact, accel_bias, dt, gravity, I_body_inv, fz_max, Qs, slots, rz_off, wb_off,
                perm, l_tpl, u_tpl, q, l, u, Ax):
    """One cycle's QP data in place (compiled: ~40 Hz of small array work): the constraint values that
    change (``Rz^T`` of each step's yaw, ``I_w^-1 [r_i]x`` of each step and foot) gathered into ``Ax``
    in CSC order, the bounds ``l``, ``u`` (gravity, the estimated bias, ``A_0 x_0``, the stance
    schedule) and the linear cost ``q`` of the states."""
    N = x_ref.shape[0]
    for k in range(N):
        yaw = x0[2] if k == 0 else x_ref[k - 1, 2]  # A_k and B_k use the yaw at x_k
        c, s = math.cos(yaw), math.sin(yaw)
        if k >= 1:
            o = rz_off + 5 * (k - 1)
            slots[o], slots[o + 1], slots[o + 2], slots[o + 3], slots[o + 4] = -dt * c, -dt * s, dt * s, -dt * c, -dt
        # I_w^-1 = Rz I_b^-1 Rz^T
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        Iw = Rz @ I_body_inv @ Rz.T
        for j in range(4):
            rx, ry, rz = r_feet[k, j, 0], r_feet[k, j, 1], r_feet[k, j, 2]
            o = wb_off + 36 * k + 9 * j
            for a in range(3):
                # (I_w^-1 [r]x)[a, :], [r]x = [[0, -rz, ry], [rz, 0, -rx], [-ry, rx, 0]]
                slots[o + 3 * a] = -dt * (Iw[a, 1] * rz - Iw[a, 2] * ry)
                slots[o + 3 * a + 1] = -dt * (-Iw[a, 0] * rz + Iw[a, 2] * rx)
                slots[o + 3 * a + 2] = -dt * (Iw[a, 0] * ry - Iw[a, 1] * rx)
    for i in range(perm.shape[0]):
        Ax[i] = slots[perm[i]]
    for i in range(l_tpl.shape[0]):
        l[i], u[i] = l_tpl[i], u_tpl[i]
    off = np.zeros(NX)
    off[11] = -gravity * dt
    for a in range(3):
        off[9 + a] += accel_bias[a] * dt
    # A_0 x_0: x_0 moved one step by its own rates
    c, s = math.cos(x0[2]), math.sin(x0[2])
    a0 = x0.copy()
    a0[0] += dt * (c * x0[6] + s * x0[7])
    a0[1] += dt * (-s * x0[6] + c * x0[7])
    a0[2] += dt * x0[8]
    for a in range(3):
        a0[3 + a] += dt * x0[9 + a]
    for k in range(N):
        for a in range(NX):
            v = off[a] + (a0[a] if k == 0 else 0.0)
            l[NX * k + a] = v
            u[NX * k + a] = v
            q[NX * k + a] = -2.0 * Qs[NX * k + a] * x_ref[k, a]
        for j in range(4):
            u[NX * N + 20 * k + 5 * j + 4] = fz_max if contact[k, j] else 0.0


@dataclass
class MpcSolution:
    forces: np.ndarray  # (N, 4, 3) world-frame ground-reaction forces per step
    states: np.ndarray  # (N, 12) predicted x_1 .. x_N
    status: str
    iterations: int

    @property
    def first(self) -> np.ndarray:
        """(4, 3) forces to apply now."""
        return self.forces[0]


class ConvexMpc:
    """Single-rigid-body convex MPC; the OSQP problem is built once in ``__init__``."""

    def __init__(self, mass: float, inertia_body: np.ndarray, horizon: int = 10, dt: float = 0.025,
                 mu: float = 0.4, fz_max: float = 160.0, q_weights=None, r_weight: float = 1e-5,
                 max_iter: int = 100, eps: float = 1e-3, terminal_weight: float = 1.0, **osqp_settings):
        self.N, self.dt, self.mass = int(horizon), float(dt), float(mass)
        self.I_body = np.asarray(inertia_body, float)
        self.I_body_inv = np.linalg.inv(self.I_body)
        self.mu, self.fz_max = float(mu), float(fz_max)
        q_weights = np.asarray(q_weights if q_weights is not None else
                               [20, 20, 5, 0, 0, 50, 0.5, 0.5, 1, 5, 5, 1], float)
        self.Q = q_weights
        self.r_weight = float(r_weight)
        N = self.N
        self.nz = NX * N + NU * N
        self._xcol = lambda k: NX * k  # column of x_{k+1}
        self._ucol = lambda k: NX * N + NU * k  # column of u_k
        self._build_pattern()
        # state weights per step, the last one (x_N) scaled by terminal_weight: it stands for the future
        self._Qs = np.tile(self.Q, (N, 1))
        self._Qs[-1] *= float(terminal_weight)
        self._Qs = self._Qs.ravel()
        P = sp.diags(np.concatenate([2.0 * self._Qs, np.full(NU * N, 2.0 * self.r_weight)])).tocsc()
        self._q = np.zeros(self.nz)
        n_con_rows = NX * N
        self._l_tpl = np.concatenate([np.zeros(n_con_rows), np.tile([-np.inf, 0.0, -np.inf, 0.0, 0.0], 4 * N)])
        self._u_tpl = np.concatenate([np.zeros(n_con_rows), np.tile([0.0, np.inf, 0.0, np.inf, self.fz_max], 4 * N)])
        self._l, self._u = self._l_tpl.copy(), self._u_tpl.copy()
        self._Ax = np.empty(len(self._perm))  # each cycle's constraint values, CSC order (_cycle_data)
        # non-zero placeholder values so that no structural entry is zero at setup
        r_nom = np.array([[0.19, -0.13, -0.27], [0.19, 0.13, -0.27], [-0.19, -0.13, -0.27], [-0.19, 0.13, -0.27]])
        x_nom = np.zeros((N, NX))
        x_nom[:, 2] = 0.3
        self._cycle(np.array([0, 0, 0.3, 0, 0, 0, 0, 0, 0, 0, 0, 0], float), x_nom, np.tile(r_nom, (N, 1, 1)),
                    np.ones((N, 4), bool), np.zeros(3))
        self._q[:] = 0.0
        A = sp.csc_matrix((self._Ax.copy(), self._A_pattern.indices, self._A_pattern.indptr),
                          shape=self._A_pattern.shape)
        self.solver = osqp.OSQP()
        self.solver.setup(P=P, q=self._q, A=A, l=self._l, u=self._u, verbose=False, warm_starting=True,
                          polishing=False, eps_abs=eps, eps_rel=eps, max_iter=max_iter, check_termination=10,
                          **{**dict(adaptive_rho=True, scaling=10), **osqp_settings})
        self._last = None
        self._z: np.ndarray | None = None
        self._y: np.ndarray | None = None

    # ---- structure (once) --------------------------------------------------------------------------
    def _build_pattern(self) -> None:
        N = self.N
        rows, cols = [], []

        def add(r, c):
            rows.append(r)
            cols.append(c)

        # slot order (must match _values): identity | -1 diag (k>=1) | Rz^T (k>=1) | p-v (k>=1) |
        # omega-B (k, foot, a, b) | v-B (k, foot, a) | friction (k, foot, 9)
        for k in range(N):
            for a in range(NX):
                add(NX * k + a, self._xcol(k) + a)
        for k in range(1, N):
            for a in range(NX):
                add(NX * k + a, self._xcol(k - 1) + a)
        self._rz_entries = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 2)]
        for k in range(1, N):
            for a, b in self._rz_entries:
                add(NX * k + a, self._xcol(k - 1) + 6 + b)
        for k in range(1, N):
            for a in range(3):
                add(NX * k + 3 + a, self._xcol(k - 1) + 9 + a)
        for k in range(N):
            for j in range(4):
                for a in range(3):
                    for b in range(3):
                        add(NX * k + 6 + a, self._ucol(k) + 3 * j + b)
        for k in range(N):
            for j in range(4):
                for a in range(3):
                    add(NX * k + 9 + a, self._ucol(k) + 3 * j + a)
        r0 = NX * N
        for k in range(N):
            for j in range(4):
                base, c = r0 + 20 * k + 5 * j, self._ucol(k) + 3 * j
                for r, (cx, cz) in enumerate([(c, c + 2), (c, c + 2), (c + 1, c + 2), (c + 1, c + 2)]):
                    add(base + r, cx)
                    add(base + r, cz)
                add(base + 4, c + 2)
        self.n_con = r0 + 20 * N
        nnz = len(rows)
        slot = np.arange(1, nnz + 1, dtype=float)
        M = sp.csc_matrix((slot, (np.array(rows), np.array(cols))), shape=(self.n_con, self.nz))
        M.sort_indices()
        assert M.nnz == nnz, "duplicate entries in the MPC constraint pattern"
        self._perm = M.data.astype(int) - 1  # CSC position -> slot
        self._A_pattern = M
        # constant slot values
        n_id = NX * N
        n_diag = NX * (N - 1)
        n_rz = 5 * (N - 1)
        n_pv = 3 * (N - 1)
        n_wb = 36 * N
        n_vb = 12 * N
        self._sl = {}
        o = 0
        for name, n in (("id", n_id), ("diag", n_diag), ("rz", n_rz), ("pv", n_pv), ("wb", n_wb), ("vb", n_vb),
                        ("fr", 36 * N)):
            self._sl[name] = slice(o, o + n)
            o += n
        self._slots = np.zeros(o)
        self._slots[self._sl["id"]] = 1.0
        self._slots[self._sl["diag"]] = -1.0
        self._slots[self._sl["pv"]] = -self.dt
        self._slots[self._sl["vb"]] = -self.dt / self.mass
        self._set_mu(self.mu)

    def _set_mu(self, mu) -> None:
        """Friction coefficient of the pyramid: one value, or one per foot (4,). Only slot values change:
        the next :meth:`solve` hands them to OSQP with the other in-place ``Ax`` updates (no re-setup)."""
        mu_feet = np.broadcast_to(np.asarray(mu, float), (4,)).copy()
        if np.any(mu_feet <= 0.0):
            raise ValueError(f"mpc mu must be > 0 per foot, got {mu_feet.tolist()}")
        self.mu_feet = mu_feet
        self.mu = float(mu_feet.min())
        blocks = np.ones((4, 9))
        blocks[:, [1, 5]] = -mu_feet[:, None]
        blocks[:, [3, 7]] = mu_feet[:, None]
        self._slots[self._sl["fr"]] = np.tile(blocks.ravel(), self.N)

    # ---- per-cycle values --------------------------------------------------------------------------
    def _cycle(self, x0, x_ref, r_feet, contact, accel_bias) -> None:
        """This cycle's Ax (CSC order), l, u and q, in place (see :func:`_cycle_data`)."""
        _cycle_data(x0, x_ref, r_feet, contact, accel_bias, self.dt, GRAVITY, self.I_body_inv, self.fz_max,
                    self._Qs, self._slots, self._sl["rz"].start, self._sl["wb"].start, self._perm, self._l_tpl,
                    self._u_tpl, self._q, self._l, self._u, self._Ax)

    # ---- the cycle ---------------------------------------------------------------------------------
    def solve(self, x0: np.ndarray, x_ref: np.ndarray, r_feet: np.ndarray, contact: np.ndarray,
              mu: float | np.ndarray | None = None, accel_bias: np.ndarray | None = None, shift: bool = False) -> MpcSolution:
        """One MPC cycle.

        x0: (12,) current state; x_ref: (N, 12) reference for x_1..x_N; r_feet: (N, 4, 3) CoM -> foot
        vectors (world) at each step u_k acts; contact: (N, 4) bool stance schedule; mu: friction
        coefficient (one, or (4,) per foot; None keeps the last one), updated in place; accel_bias: (3,)
        estimated unmodelled linear acceleration (world) that the forces must also compensate; shift:
        warm-start from the previous solution advanced by one step (else from it as it is).
        """
        N = self.N
        if mu is not None and not np.array_equal(np.broadcast_to(np.asarray(mu, float), (4,)), self.mu_feet):
            self._set_mu(mu)
        self._cycle(np.asarray(x0, float), np.asarray(x_ref, float), np.asarray(r_feet, float),
                    np.asarray(contact, bool), np.zeros(3) if accel_bias is None else np.asarray(accel_bias, float))
        self.solver.update(q=self._q, l=self._l, u=self._u, Ax=self._Ax)
        if shift and self._z is not None:
            # warm start from the previous plan moved one step on (the solve period is about one step)
            z, y = self._z, self._y
            zs = np.concatenate([z[NX:NX * N], z[NX * (N - 1):NX * N], z[NX * N + NU:], z[-NU:]])
            nd = NX * N
            ys = np.concatenate([y[NX:nd], y[nd - NX:nd], y[nd + 20:], y[-20:]])
            self.solver.warm_start(x=zs, y=ys)
        res = self.solver.solve(raise_error=False)
        z = res.x
        status = res.info.status
        if z is None or not np.all(np.isfinite(z)):
            if self._last is not None:
                return self._last
            z = np.zeros(self.nz)
        else:
            self._z, self._y = z.copy(), res.y.copy()
        sol = MpcSolution(forces=z[NX * N:].reshape(N, 4, 3), states=z[:NX * N].reshape(N, NX),
                          status=str(status), iterations=int(res.info.iter))
        self._last = sol
        return sol
