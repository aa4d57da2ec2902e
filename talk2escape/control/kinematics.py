"""Pinocchio model of the Go2 built from the facts in :mod:`talk2escape.robot.go2` (no simulator needed).

The model is a free-flyer base with the four legs added in Unitree order (FR, FL, RR, RL), so its
joint vector *is* a Unitree ``LowState.q``: no reordering happens here. The base is kept at the
identity pose, so every quantity is expressed in the base frame.

``LegKinematics.compute(q, dq)`` returns foot positions, foot velocities and 3x3 leg Jacobians, all
in the base frame and in Unitree leg order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from talk2escape.control import kernels
from talk2escape.robot import go2

LEGS = go2.UNITREE_LEGS  # FR, FL, RR, RL
GRAVITY = 9.81

try:  # what np.einsum runs without ``optimize``, minus its dispatch layers (500 Hz, tiny operands)
    from numpy._core._multiarray_umath import c_einsum as einsum
except ImportError:  # pragma: no cover - numpy 1.x layout
    einsum = np.einsum


def _quat_wxyz_to_mat(q) -> np.ndarray:
    w, x, y, z = q.tolist() if isinstance(q, np.ndarray) else q
    n = (w * w + x * x + y * y + z * z) ** 0.5
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _inertia(mass: float, inertial: dict, mirror_x: bool = False, mirror_y: bool = False) -> pin.Inertia:
    """A pin.Inertia from a (pos, principal quat, diag) inertial, optionally mirrored across x=0 / y=0."""
    M = np.diag([-1.0 if mirror_x else 1.0, -1.0 if mirror_y else 1.0, 1.0])
    R = _quat_wxyz_to_mat(inertial["quat"])
    I = R @ np.diag(inertial["diag"]) @ R.T
    I = M @ I @ M  # a reflection keeps the tensor symmetric positive definite
    c = M @ np.asarray(inertial["pos"], float)
    return pin.Inertia(mass, c, I)


def build_model(payload_mass: float = 0.0, payload_pos=(-0.02, 0.0, 0.12)) -> pin.Model:
    """The Go2 as a pin.Model: free flyer + 12 revolute joints in Unitree order, foot frames ``<LEG>_foot``."""
    model = pin.Model()
    model.name = "go2"
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    base_I = _inertia(go2.BASE_MASS, go2.BASE_INERTIAL)
    if payload_mass > 0.0:  # the servo camera on the back, lumped as a small box
        base_I = base_I + pin.Inertia(payload_mass, np.asarray(payload_pos, float), np.eye(3) * 1e-4)
    model.appendBodyToJoint(root, base_I, pin.SE3.Identity())
    model.addBodyFrame("base", root, pin.SE3.Identity(), 0)
    for leg in LEGS:
        front, left = leg.startswith("F"), leg.endswith("L")
        side = 1.0 if left else -1.0
        hip = model.addJoint(root, pin.JointModelRX(), pin.SE3(np.eye(3), np.array(go2.HIP_OFFSETS[leg], float)),
                             f"{leg}_hip_joint")
        model.appendBodyToJoint(hip, _inertia(go2.HIP_MASS, go2.HIP_INERTIAL_FRONT_LEFT, not front, not left),
                                pin.SE3.Identity())
        thigh = model.addJoint(hip, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.0, side * go2.THIGH_OFFSET, 0.0])),
                               f"{leg}_thigh_joint")
        model.appendBodyToJoint(thigh, _inertia(go2.THIGH_MASS, go2.THIGH_INERTIAL_LEFT, False, not left),
                                pin.SE3.Identity())
        calf = model.addJoint(thigh, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.0, 0.0, -go2.THIGH_LENGTH])),
                              f"{leg}_calf_joint")
        model.appendBodyToJoint(calf, _inertia(go2.CALF_MASS, go2.CALF_INERTIAL_LEFT, False, not left),
                                pin.SE3.Identity())
        model.addFrame(pin.Frame(f"{leg}_foot", calf, 0,
                                 pin.SE3(np.eye(3), np.array([go2.FOOT_OFFSET_X, 0.0, -go2.CALF_LENGTH])),
                                 pin.FrameType.OP_FRAME))
    lo, hi = go2.JOINT_RANGES[:, 0], go2.JOINT_RANGES[:, 1]
    model.lowerPositionLimit[7:] = lo
    model.upperPositionLimit[7:] = hi
    model.effortLimit[6:] = go2.TORQUE_LIMITS
    return model


@dataclass
class LegState:
    """Leg kinematics at one instant, base frame, Unitree leg order."""

    foot_pos: np.ndarray  # (4, 3) foot sphere centres
    foot_vel: np.ndarray  # (4, 3) foot velocities relative to the base (J dq)
    jac: np.ndarray  # (4, 3, 3) d foot_pos / d (hip, thigh, calf)


class LegKinematics:
    """Foot positions, velocities, Jacobians and leg gravity torques from a Go2 pin.Model."""

    def __init__(self, payload_mass: float = 0.0):
        self.model = build_model(payload_mass)
        self.data = self.model.createData()
        self.foot_frames = [self.model.getFrameId(f"{leg}_foot") for leg in LEGS]
        self._q = pin.neutral(self.model)  # base at identity: x y z qx qy qz qw
        self._v = np.zeros(self.model.nv)
        self._rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._zeros12 = np.zeros(12)
        self.total_mass = float(sum(i.mass for i in self.model.inertias))

    def compute(self, q: np.ndarray, dq: np.ndarray | None = None) -> LegState:
        """Kinematics of all four legs at joint positions ``q`` (Unitree order): the closed form of
        control/kernels.py (500 Hz), equal to Pinocchio's to rounding (:meth:`compute_pinocchio`)."""
        pos, vel, jac = np.empty((4, 3)), np.empty((4, 3)), np.empty((4, 3, 3))
        q = np.asarray(q, float)
        kernels.leg_kinematics(q, self._zeros12 if dq is None else np.asarray(dq, float), kernels.HIP_ORIGINS,
                               kernels.SIDES, kernels.LEG_LENGTHS, pos, vel, jac)
        return LegState(foot_pos=pos, foot_vel=vel, jac=jac)

    def compute_pinocchio(self, q: np.ndarray, dq: np.ndarray | None = None) -> LegState:
        """:meth:`compute` through the Pinocchio model (the reference the closed form is tested against)."""
        m, d = self.model, self.data
        self._q[7:] = q
        pin.computeJointJacobians(m, d, self._q)  # runs the forward kinematics too
        pin.updateFramePlacements(m, d)
        pos = np.empty((4, 3))
        jac = np.empty((4, 3, 3))
        for i, fid in enumerate(self.foot_frames):
            pos[i] = d.oMf[fid].translation
            J = pin.getFrameJacobian(m, d, fid, self._rf)
            jac[i] = J[:3, 6 + 3 * i:9 + 3 * i]
        vel = np.zeros((4, 3)) if dq is None else einsum("lij,lj->li", jac, np.asarray(dq).reshape(4, 3))
        return LegState(foot_pos=pos, foot_vel=vel, jac=jac)

    def foot_positions(self, q: np.ndarray) -> np.ndarray:
        return self.compute(q).foot_pos

    def leg_gravity(self, q: np.ndarray, gravity_base: np.ndarray) -> np.ndarray:
        """Joint torques (12,) that hold each leg's own weight; ``gravity_base`` is g in the base frame
        (closed form, control/kernels.py; :meth:`leg_gravity_pinocchio` is the reference)."""
        tau = np.empty(12)
        kernels.leg_gravity(np.asarray(q, float), np.asarray(gravity_base, float), kernels.SIDES, kernels.LEG_LENGTHS,
                            kernels.COM_HIP, kernels.COM_THIGH, kernels.COM_CALF, kernels.LINK_MASSES, tau)
        return tau

    def leg_gravity_pinocchio(self, q: np.ndarray, gravity_base: np.ndarray) -> np.ndarray:
        m, d = self.model, self.data
        self._q[7:] = q
        m.gravity.linear = np.asarray(gravity_base, float)
        tau = pin.computeGeneralizedGravity(m, d, self._q)
        return tau[6:].copy()

    def composite_inertia(self, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """(mass, CoM in the base frame, 3x3 rotational inertia about the CoM) of the whole robot at ``q``."""
        m, d = self.model, self.data
        qq = pin.neutral(m)
        qq[7:] = q
        pin.ccrba(m, d, qq, np.zeros(m.nv))
        Ig = d.Ig  # centroidal inertia (about the CoM, world = base axes)
        return float(Ig.mass), pin.centerOfMass(m, d, qq).copy(), Ig.inertia.copy()

    def inverse_kinematics(self, leg: int, foot_target: np.ndarray, q0: np.ndarray, iters: int = 20) -> np.ndarray:
        """Damped-least-squares IK for one leg (base frame target); returns that leg's three angles."""
        q = np.asarray(q0, float).copy()
        for _ in range(iters):
            ls = self.compute(q)
            err = foot_target - ls.foot_pos[leg]
            if np.linalg.norm(err) < 1e-6:
                break
            J = ls.jac[leg]
            q[3 * leg:3 * leg + 3] += np.linalg.solve(J.T @ J + 1e-6 * np.eye(3), J.T @ err)
        return q[3 * leg:3 * leg + 3]
