"""One typed configuration per run.

Every command builds a :class:`RunConfig` (defaults, optionally a YAML file, then command-line
overrides) and writes it as ``config.yaml`` into its output folder, so a run can be reproduced from
its folder alone. Each layer owns one section; sections only hold plain values.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator


class _Section(BaseModel):
    # Unknown keys are almost always typos in a hand-written YAML file: refuse them loudly.
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


def _range_check(lo: float, hi: float, n: int | None = None, what: str = "value", magnitude: bool = False):
    """A pydantic after-validator: one number, or a list of ``n`` (``n`` None: the list only), each in
    [lo, hi] (``magnitude``: |value| <= hi)."""

    def check(v):
        if isinstance(v, list):
            if n is not None and len(v) != n:
                raise ValueError(f"expected one {what} or {n} of them, got a list of {len(v)}")
            values = v
        else:
            values = [v]
        for x in values:
            if magnitude and not abs(x) <= hi:
                raise ValueError(f"{x:g} outside [-{hi:g}, {hi:g}]")
            if not magnitude and not lo <= x <= hi:
                raise ValueError(f"{x:g} outside [{lo:g}, {hi:g}]")
        return v

    return AfterValidator(check)


# Per-motor values (one for all, or 12 in Unitree motor order: FR hip thigh calf, FL, RR, RL) and 3-vectors:
# the hard validity ranges (what the simulator can honour); the plausible ranges are in talk2escape.sim.reality.
MotorStrength = Annotated[float | list[float], _range_check(0.1, 2.0, 12, "factor")]
JointDamping = Annotated[float | list[float], _range_check(0.0, 10.0, 12, "damping")]
PayloadOffset = Annotated[list[float], Field(min_length=3, max_length=3), _range_check(0.0, 0.3, magnitude=True)]
GyroBias = Annotated[list[float], Field(min_length=3, max_length=3), _range_check(0.0, 0.5, magnitude=True)]


def per_motor(value: float | list[float]) -> list[float]:
    """A per-motor field (one value or 12) as 12 floats in Unitree motor order."""
    return [float(value)] * 12 if not isinstance(value, list) else [float(v) for v in value]


class RobotConfig(_Section):
    """Which Go2 model to load, its joint properties for torque control, and how the simulated robot differs
    from the nominal one (motors, latency, payload, IMU): the defaults are the nominal robot, and
    ``t2e sim serve --reality`` fills them in for a robot the controller does not know."""

    model: Literal["builtin", "menagerie"] = "builtin"
    # Identified Go2 joint values (torque control): menagerie's damping of 2 over-damps the legs.
    joint_damping: JointDamping = Field(0.2, description="N m s/rad viscous friction on every leg joint (one value, "
                                        "or 12 in Unitree motor order)")
    joint_armature: float = Field(0.02, ge=0.0, description="kg m^2 reflected rotor inertia")
    joint_frictionloss: float = Field(0.2, ge=0.0, description="N m dry friction")
    foot_friction: float = Field(0.8, gt=0.0)
    start: Literal["standing", "lying"] = "standing"
    # ---- the simulated robot against the nominal one (all nominal by default) ------------------------------
    motor_strength: MotorStrength = Field(1.0, description="torque produced / torque commanded (one value, or 12 in "
                                          "Unitree motor order); the reported tau_est stays the commanded torque")
    command_latency_s: float = Field(0.0, ge=0.0, le=0.1, description="s after its arrival a LowCmd takes effect "
                                     "(DDS + motor board; rounded to 500 Hz ticks)")
    actuator_lag_s: float = Field(0.0, ge=0.0, le=0.05, description="s, first-order lag time constant of the motor "
                                  "torque behind the motor board's torque law (0: none)")
    payload_mass_kg: float = Field(0.0, ge=0.0, le=10.0, description="kg of extra mass on the trunk (the trunk's "
                                   "mass, CoM and inertia change accordingly)")
    payload_com_offset_m: PayloadOffset = Field([0.0, 0.0, 0.0], description="m, where the extra mass sits relative "
                                                "to the trunk's CoM (trunk frame)")
    imu_gyro_bias_rad_s: GyroBias = Field([0.0, 0.0, 0.0], description="rad/s added to the reported gyroscope")


class ServoConfig(_Section):
    """Yaw servo that carries the camera (defaults: a Dynamixel XM430-class servo)."""

    max_speed: float = Field(5.5, gt=0.0, description="rad/s, profile velocity limit")
    max_torque: float = Field(3.0, gt=0.0, description="N m, stall torque")
    kp: float = Field(20.0, gt=0.0, description="N m/rad position gain")
    damping_ratio: float = Field(1.0, gt=0.0)
    settle_tolerance: float = Field(math.radians(1.0), gt=0.0, description="rad")
    settle_speed: float = Field(0.05, gt=0.0, description="rad/s below which the servo counts as still")
    settle_timeout: float = Field(2.0, gt=0.0, description="s of simulated time per view")
    mass: float = Field(0.082, gt=0.0, description="kg, servo body")


class CameraConfig(_Section):
    """RealSense-D435-like RGB-D camera on the servo horn."""

    width: int = Field(320, ge=16, le=4096)
    height: int = Field(240, ge=16, le=4096)
    hfov_deg: float = Field(87.0, gt=10.0, lt=170.0)
    vfov_deg: float = Field(58.0, gt=10.0, lt=170.0)
    depth_min: float = Field(0.2, gt=0.0, description="m; nearer returns are invalid (0)")
    depth_max: float = Field(8.0, gt=0.0, description="m; farther returns are invalid (0)")
    mass: float = Field(0.072, gt=0.0, description="kg (D435 datasheet)")
    shadows: bool = False  # shadows cost ~10x on llvmpipe and add nothing to depth or labels
    # The depth stream the odometry and the obstacle check read every 0.1 s (grab_depth), at its own
    # resolution as on a D435 (its depth and colour streams are configured apart): the prompt views
    # keep width x height. Height follows the aspect ratio. None: the colour resolution.
    # 320 with odometry.stride 2 feeds kiss-icp exactly the cloud it was tuned on; 160 with stride 1 (the
    # same point density, median over a 2x wider footprint) doubled the bench drift (1.1-1.8 % vs 0.55 %).
    depth_width: int | None = Field(320, ge=16, le=4096, description="px, odometry depth frames")

    @property
    def depth_size(self) -> tuple[int, int]:
        """(width, height) of the odometry depth frames."""
        if self.depth_width is None:
            return self.width, self.height
        return self.depth_width, max(1, round(self.depth_width * self.height / self.width))


class SimConfig(_Section):
    timestep: float = Field(0.002, gt=0.0, le=0.002, description="s; leg control runs every step")
    gl: Literal["egl", "osmesa", "glfw"] = "egl"
    gravity: float = 9.81
    hang: bool = Field(False, description="hold the trunk as a test stand does (welded to a fixed anchor hang_clearance_m "
                       "above the standing height, so the feet are in the air): `t2e sim serve --hang`")
    hang_clearance_m: float = Field(0.15, ge=0.0, le=1.0, description="m the hung trunk is above its standing height")


class MjxConfig(_Section):
    """The batched GPU backend (MuJoCo MJX + the controller in JAX; talk2escape.control.jax_locomotion).

    The MJX scene is the built-in Go2 with its payload on flat ground with only the four foot spheres
    colliding; the solver settings below were chosen by measurement (docs/mjx.md).
    """

    solver: Literal["newton", "cg"] = "newton"
    iterations: int = Field(2, ge=1, le=100, description="constraint-solver iterations per physics step")
    ls_iterations: int = Field(4, ge=1, le=50, description="line-search iterations per solver iteration")
    cone: Literal["pyramidal", "elliptic"] = "pyramidal"
    qp_iterations: int = Field(40, ge=5, le=500, description="fixed ADMM iterations per batched MPC solve")
    qp_rho: float = Field(0.001, gt=0.0, description="ADMM penalty on the scaled problem (measured: docs/mjx.md)")
    qp_kkt: Literal["inverse", "riccati"] = Field("riccati", description="how each ADMM iteration solves its KKT "
                                                  "system: the inverted condensed matrix, or a Riccati recursion "
                                                  "over the horizon (same iterates)")
    contact_threshold: float = Field(8.0, ge=0.0, description="N of foot normal force that counts as contact")
    # full float32 by default: the condensed MPC QP is ill-conditioned, and a GPU's default (TF32) products
    # could move its solution; the multi-pass presets run on tensor cores at close to float32 accuracy
    matmul_precision: Literal["float32", "TF32_TF32_F32_X3", "BF16_BF16_F32_X6", "BF16_BF16_F32_X3",
                              "tensorfloat32"] = Field("float32", description="JAX matrix-product precision of the "
                                                                               "batched rollout")


class LocomotionConfig(_Section):
    """Convex-MPC trot controller (talk2escape.control; see docs/locomotion.md for tuning)."""

    estimator: Literal["kalman", "ground_truth"] = "kalman"  # ground_truth: debugging only
    # MPC
    mpc_horizon: int = Field(10, ge=2, le=30, description="steps")
    mpc_dt: float = Field(0.028, gt=0.0, le=0.05, description="s per MPC step")
    mpc_every_ticks: int = Field(14, ge=1, description="500 Hz ticks between MPC solves (14: 35.7 Hz)")
    mu: float = Field(0.4, gt=0.0, le=2.0, description="friction coefficient of the MPC's pyramid")
    fz_max: float = Field(150.0, gt=0.0, description="N, largest normal force per foot")
    # yaw, z, vx and vy weights, terminal weight, disturbance tau, step height, Raibert gain, swing damping and trunk
    # height: the set `t2e tune` found (docs/locomotion.md, "Tuned defaults"; the hand-set values it started from:
    # assets/configs/locomotion_untuned.yaml)
    q_weights: tuple[float, float, float, float, float, float, float, float, float, float, float, float] = (
        25.0, 25.0, 16.803304413070233, 20.0, 20.0, 25.84038030511988, 1.0, 1.0, 1.0, 9.171547857687472,
        11.380220264139888, 5.0)  # roll pitch yaw, xyz, wxyz, vxyz
    r_weight: float = Field(1e-5, gt=0.0, description="force weight")
    terminal_weight: float = Field(1.445645365751208, ge=0.0, description="factor on the state weights of the last MPC step")
    osqp_eps: float = Field(1e-4, gt=0.0)
    osqp_max_iter: int = Field(100, ge=10)
    inertia_scale: float = Field(1.0, gt=0.0, description="scales the locked-joint composite inertia")
    payload_mass: float = Field(0.166, ge=0.0, description="kg on the back (servo + camera)")
    disturbance_tau: float = Field(0.11188034364354048, ge=0.0, description="s, disturbance-observer time constant (0: off)")
    disturbance_max: float = Field(3.0, ge=0.0, description="m/s^2, clamp of the estimated trunk acceleration bias")
    # reference
    body_height: float = Field(0.31, gt=0.1, lt=0.4, description="m, base origin above the ground")
    max_pos_error: float = Field(0.1, ge=0.0, description="m, clamp of the integrated desired position")
    max_yaw_error: float = Field(0.2, ge=0.0, description="rad, clamp of the integrated desired yaw")
    lin_accel_limit: float = Field(2.0, gt=0.0, description="m/s^2, command ramp")
    yaw_accel_limit: float = Field(4.0, gt=0.0, description="rad/s^2, command ramp")
    max_vx: float = Field(1.0, gt=0.0)
    max_vy: float = Field(0.5, gt=0.0)
    max_wz: float = Field(1.5, gt=0.0)
    # gait and swing
    gait_period: float = Field(0.4, gt=0.1, description="s per trot cycle")
    step_height: float = Field(0.052158290188755396, gt=0.0, description="m, swing apex above the ground")
    raibert_k: float = Field(0.05772347377428189, ge=0.0, description="s, foothold velocity feedback gain")
    max_foothold_offset: float = Field(0.15, gt=0.0, description="m, largest Raibert offset from the hip")
    swing_kp: tuple[float, float, float] = (3000.0, 3000.0, 3000.0)  # N/m, Cartesian swing PD (base frame)
    swing_kd: tuple[float, float, float] = (120.0, 60.0, 120.0)  # N s/m (x, y, z)
    stance_kd: float = Field(0.0, ge=0.0, description="N m s/rad joint damping added on stance legs")
    swing_joint_damping: bool = Field(False, description="run the swing legs' damping on the motor boards (LowCmd kd "
                                      "toward the desired joint velocity) instead of in the torque: robust to the "
                                      "latency of a network link (t2e deploy turns it on)")
    joint_damping_comp: float = Field(0.2, ge=0.0, description="N m s/rad viscous joint friction fed forward")
    joint_friction_comp: float = Field(0.2, ge=0.0, description="N m Coulomb joint friction fed forward")
    touchdown_depth: float = Field(0.003, ge=0.0, description="m, swing ends this far below the ground")
    touchdown_speed: float = Field(0.3, ge=0.0, description="m/s, a late foot keeps reaching down this fast")
    late_contact_phase: float = Field(0.25, ge=0.0, le=1.0,
                                      description="stance share after which a foot is loaded even without contact")
    # a leg touching an obstacle: unexpected swing-leg effort (feedback force beyond the free swing)
    leg_contact_detect: bool = False  # experimental, not validated yet (docs/locomotion.md)
    leg_contact_force: float = Field(120.0, gt=0.0, description="N of horizontal swing feedback force that means "
                                     "the leg is pushing against something")
    leg_contact_ticks: int = Field(8, ge=1, description="500 Hz ticks in a row above leg_contact_force")
    leg_contact_phase: tuple[float, float] = (0.15, 0.85)  # swing share judged (not liftoff or touchdown)
    leg_contact_backoff_speed: float = Field(0.15, ge=0.0, description="m/s away from the touched obstacle")
    leg_contact_backoff_s: float = Field(0.6, ge=0.0, description="s of backing off after a touch")
    # stand up / safety
    stand_up_time: float = Field(1.2, gt=0.0, description="s, lying -> standing joint interpolation")
    stand_up_kp: float = Field(60.0, gt=0.0)
    stand_up_kd: float = Field(2.0, ge=0.0)
    fall_angle: float = Field(1.0, gt=0.0, description="rad of roll/pitch beyond which the legs go limp-damped")
    fall_height: float = Field(0.14, ge=0.0, description="m; a balancing trunk lower than this over its lowest "
                               "foot (leg kinematics) for fall_height_s has fallen too (0: off)")
    fall_height_s: float = Field(0.3, gt=0.0)
    # fall recovery (control/recovery.py). None: the caller decides (the simulated episode and benches
    # turn it on; `t2e deploy` and `t2e sim serve` leave it off); True/False: always / never.
    fall_recovery: bool | None = None
    recovery_damping_s: float = Field(0.3, ge=0.0, description="s of joint damping after a fall before recovering")
    recovery_settle_rate: float = Field(0.5, gt=0.0, description="rad/s of trunk rotation below which it lies still")
    recovery_settle_max_s: float = Field(0.3, ge=0.0, description="s the recovery waits for it to lie still per move")
    recovery_kp: float = Field(50.0, gt=0.0, description="joint PD stiffness of the recovery moves")
    recovery_kd: float = Field(2.0, ge=0.0)
    recovery_stand_up_time: float = Field(0.8, gt=0.0, description="s of the stand-up that ends a recovery")
    recovery_max_moves: int = Field(6, ge=1, description="roll moves before the recovery gives up (stays fallen)")
    # Kalman filter
    kf_accel_noise: float = Field(0.5, gt=0.0, description="m/s^2 IMU acceleration noise")
    kf_foot_vel_noise: float = Field(0.05, gt=0.0, description="m/s stance-foot velocity noise")
    kf_gain_freeze_tol: float = Field(1e-4, ge=0.0, description="reuse a converged Kalman gain (0: recompute every tick)")
    kf_slip_gate: float = Field(0.25, ge=0.0, description="m/s; a stance foot faster than this over the ground "
                                "(IMU-propagated base velocity) is down-weighted in the filter (0: off)")
    kf_slip_noise: float = Field(1.0, gt=0.0, description="m/s, velocity noise of a down-weighted (slipping) foot")
    # slip detection and reaction (control/slip.py)
    slip_detect: bool = True
    slip_speed: float = Field(0.2, gt=0.0, description="m/s of stance-foot speed over the ground that counts as a slip")
    slip_min_stance_phase: float = Field(0.15, ge=0.0, lt=1.0, description="stance share before a foot is judged "
                                         "(touchdown transients)")
    slip_confirm_ticks: int = Field(3, ge=1, description="500 Hz ticks in a row a foot must slip")
    slip_force_ratio: float = Field(0.35, ge=0.0, le=1.0, description="measured/planned normal force below which a "
                                    "loaded foot is not bearing its share")
    slip_min_planned_fz: float = Field(30.0, ge=0.0, description="N of planned normal force for the force test")
    slip_mu: float = Field(0.2, gt=0.0, le=2.0, description="MPC friction coefficient right after a slip")
    slip_hold_s: float = Field(1.5, ge=0.0, description="s the lowered friction (and the slipping flag) is held")
    slip_mu_recover_rate: float = Field(0.1, gt=0.0, description="1/s, ramp of the MPC friction back to mu")
    slip_speed_scale: float = Field(0.6, gt=0.0, le=1.0, description="command speed factor right after a slip")
    slip_yaw_scale: float = Field(0.5, gt=0.0, le=1.0, description="command yaw-rate factor right after a slip")
    slip_slow_tau: float = Field(0.5, gt=0.0, description="s, the slow-down relaxes back to 1 with this time constant")


class WorldConfig(_Section):
    """Which world the robot is dropped into (procedural houses come from the worlds layer)."""

    name: str = "demo_room"
    seed: int = 0


class DialogueConfig(_Section):
    """Talk2Escape: when to ask for help (trigger), who answers (oracle or human), how to ask."""

    trigger: Literal["none", "repeat", "deviation", "hybrid", "periodic", "human"] = "deviation"
    repeat_radius: float = Field(0.5, gt=0.0, description="m, r_rep: a visit is strictly within this xy radius")
    repeat_count: int = Field(3, ge=1, description="n_rep: visits (the current one included) that fire")
    deviation_window: int = Field(2, ge=1, description="k_away: reasoning steps per moving-average window")
    periodic_every: int = Field(5, ge=1, description="k_per: periodic fires at steps k, 2k, ... (0-based)")
    # true: the repeat and deviation triggers judge only the steps since the last question (a hint changes the
    # agent's plan; distances or visits from before it say little about the new plan). It asks less, but on the
    # quick-start episode the second question then came too late and the rescue failed (measured), so it is off
    windows_since_question: bool = False
    oracle: Literal["euclidean", "geodesic"] = "euclidean"
    d_th: float = Field(1.0, gt=0.0, description="m; closer than this the oracle says 'very close'")
    geodesic_lookahead: float = Field(1.0, gt=0.0,
                                      description="m: the least leg of the shortest path the geodesic hint tells")
    pose_source: Literal["fused", "ground_truth"] = "fused"  # which pose feeds the monitor
    human_timeout_s: float = Field(60.0, gt=0.0, description="s a person has to answer a question")
    human_poll_timeout_s: float = Field(3.0, gt=0.0, description="s for the per-step 'Intervene? [y/N]' poll")
    human: Literal["terminal", "web"] = "terminal"  # where the person answers: this terminal or the web console
    translator: Literal["offline", "mllm"] = "offline"
    min_label_fraction: float = Field(0.005, ge=0.0, lt=1.0, description="share of a view a landmark must cover")


class MllmLatencyConfig(_Section):
    """Simulated-time latency charged per MLLM call, so a slow model costs what it would on the robot."""

    mode: Literal["measured", "fixed", "uniform"] = "measured"  # measured: the call's wall (or recorded) time
    fixed_s: float = Field(3.0, ge=0.0, description="s per call in mode 'fixed'")
    uniform_s: tuple[float, float] = Field((2.0, 8.0), description="s, [low, high] per call in mode 'uniform'")

    @field_validator("uniform_s")
    @classmethod
    def _ordered_range(cls, value: tuple[float, float]) -> tuple[float, float]:
        low, high = value
        if not 0.0 <= low <= high:
            raise ValueError(f"uniform_s must satisfy 0 <= low <= high, got {list(value)}")
        return value


class MllmConfig(_Section):
    """Which multimodal LLM answers the navigation prompts (see docs/mllm.md).

    API keys are never part of the configuration: ``api_key_env`` names the environment variable that
    holds the key (``None``: the backend's default variable, OPENAI_API_KEY or GEMINI_API_KEY;
    ``""``: no key at all, for a server without authentication).
    """

    backend: Literal["offline", "openai", "gemini", "replay"] = "offline"
    model: str | None = None  # None: the backend's default model
    base_url: str | None = None  # OpenAI-compatible server, e.g. http://localhost:8000/v1 (vLLM)
    api_key_env: str | None = None
    temperature: float = Field(0.0, ge=0.0, le=2.0)
    timeout_s: float = Field(60.0, gt=0.0, description="s per request before it counts as failed")
    max_reasks: int = Field(2, ge=0, le=5, description="re-asks after a malformed answer or failed request")
    max_tokens: int = Field(2048, ge=16)
    cache: str | None = None  # SQLite answer cache path; None: mllm_cache.sqlite inside the run folder
    replay_from: str | None = None  # run folder (or cache file) that backend 'replay' answers from
    # how 'replay' matches a call to a recorded one: 'prompt' (the same prompt: a faithful re-run) or 'sequence'
    # (the recorded calls in order, whatever is asked: the same decisions, step by step, for re-simulating a robot
    # run whose camera saw other images, so that the runs differ by how the robot moved and not by what it chose)
    replay_order: Literal["prompt", "sequence"] = "prompt"
    latency: MllmLatencyConfig = MllmLatencyConfig()
    preflight: bool = True  # one cheap reachability check (GET <base_url>/models) before the robot moves
    max_consecutive_failures: int = Field(6, ge=0, description="failed requests in a row (re-sends included) that "
                                          "end the episode as aborted_mllm; 0: never")

    @field_validator("api_key_env")
    @classmethod
    def _names_a_variable(cls, value: str | None) -> str | None:
        if value is None or value == "":  # "": a server without authentication, never send a key
            return value
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", value) or value.startswith(("sk-", "AIza")):
            raise ValueError(
                "api_key_env must name an environment variable (e.g. OPENAI_API_KEY); "
                "never put the key itself into the configuration"
            )
        return value


class FaultConfig(_Section):
    """Fault injection (simulation only). ``preset`` fills every field left as null; see sim/faults.py
    for the presets and where their numbers come from."""

    preset: Literal["none", "mild", "field"] = "none"
    seed: int | None = None  # None: the run seed
    gyro_bias_init_dps: float | None = Field(None, ge=0.0, description="deg/s, std of the initial yaw-rate bias")
    gyro_bias_walk_dps_rt_s: float | None = Field(None, ge=0.0, description="deg/s/sqrt(s), yaw-bias random walk")
    leg_odom_scale_error: float | None = Field(None, ge=-0.5, le=0.5, description="fractional joint-velocity scale error")
    slip_patches: int | None = Field(None, ge=0, description="low-friction floor patches near the start")
    slip_patch_friction: float | None = Field(None, gt=0.0)
    slip_patch_size_m: float | None = Field(None, gt=0.0)
    slip_event_rate_hz: float | None = Field(None, ge=0.0, description="random one-foot slip events per second")
    slip_event_friction: float | None = Field(None, gt=0.0)
    slip_event_duration_s: float | None = Field(None, gt=0.0)
    push_interval_s: float | None = Field(None, ge=0.0, description="mean s between random lateral pushes (0: none)")
    push_force_n: float | None = Field(None, ge=0.0)
    push_duration_s: float | None = Field(None, gt=0.0)
    depth_noise_coeff: float | None = Field(None, ge=0.0, description="depth noise std = coeff * z^2 (m)")
    depth_hole_fraction: float | None = Field(None, ge=0.0, lt=1.0, description="share of pixels lost in holes")
    dropped_frame_prob: float | None = Field(None, ge=0.0, lt=1.0)
    camera_latency_s: float | None = Field(None, ge=0.0, le=0.2)


class TrackerConfig(_Section):
    """Point-to-point tracker: receding-horizon planner (CasADi/IPOPT) + ruckig velocity smoothing."""

    rate_hz: float = Field(10.0, ge=1.0, le=50.0, description="replanning rate")
    # The tracker's velocity smoothing (ruckig) and its pose read run every N control ticks: the
    # locomotion controller ramps the command at 500 Hz anyway, and 500 Hz Python work here cost
    # ~15 % of an episode's CPU. 1 = every tick.
    control_every_ticks: int = Field(5, ge=1, le=50, description="500 Hz ticks per tracker step (5: 100 Hz)")
    horizon: int = Field(12, ge=3, le=50, description="planner steps")
    horizon_dt: float = Field(0.15, gt=0.0, description="s per planner step")
    max_vx: float = Field(0.6, gt=0.0, description="m/s forward")
    min_vx: float = Field(-0.2, le=0.0, description="m/s (negative: backing up allowed)")
    max_vy: float = Field(0.25, ge=0.0, description="m/s sideways")
    max_wz: float = Field(1.0, gt=0.0, description="rad/s")
    max_accel: float = Field(0.8, gt=0.0, description="m/s^2")
    max_yaw_accel: float = Field(2.0, gt=0.0, description="rad/s^2")
    max_jerk: float = Field(4.0, gt=0.0, description="m/s^3 (ruckig)")
    max_yaw_jerk: float = Field(8.0, gt=0.0, description="rad/s^3 (ruckig)")
    goal_tolerance: float = Field(0.08, gt=0.0, description="m; arrival radius in the odometry frame")
    arrive_speed: float = Field(0.06, gt=0.0, description="m/s; arrival also needs the command this slow")
    corner_radius: float = Field(0.3, gt=0.0, description="m; when following a path, the next corner is taken this close")
    blocked_corner_radius: float = Field(0.6, gt=0.0, description="m; held by the safety stop this close to a corner "
                                         "of the path, take the next corner (the jamb beside a doorway's corner is "
                                         "not in the way of the next leg)")
    blocked_facing_deg: float = Field(15.0, gt=0.0, le=180.0, description="deg; held by the safety stop while the "
                                      "target is farther off the nose than this, the robot is still turning to it")
    blocked_turn_gain: float = Field(1.5, ge=0.0, description="1/s; held by the safety stop, the robot turns to face "
                                     "its target at this rate per radian off the nose")
    yaw_tolerance: float = Field(0.15, gt=0.0, description="rad, when a goal yaw is given")
    face_target_beyond: float = Field(0.5, gt=0.0, description="m; farther than this the robot faces the target")
    w_pos: float = 4.0
    w_terminal: float = 20.0
    w_heading: float = 3.0
    w_u: float = 0.05
    w_du: float = 2.0
    lateral_penalty: float = Field(4.0, ge=0.0, description="sideways motion costs this much more than forward")
    stop_distance: float = Field(0.35, ge=0.0, description="m free space ahead below which forward motion stops")
    safety_half_width: float = Field(0.22, gt=0.0, description="m, half width of the swept corridor")
    body_front: float = Field(0.33, ge=0.0, description="m from the base origin to the nose")
    obstacle_min_height: float = Field(0.05, description="m above the base frame's floor projection")
    obstacle_max_height: float = Field(0.6, description="m")
    slip_speed_scale: float = Field(0.5, gt=0.0, le=1.0, description="speed and yaw-rate factor while the locomotion "
                                    "controller reports slipping (a slippery stretch)")
    # a walk that neither moves stall_move_m nor turns stall_turn_rad in stall_s is held by something the safety stop
    # does not see (a door jamb at the shoulder, a chair over the back): it ends, and the agent plans again
    stall_s: float = Field(4.0, gt=0.0, description="s without progress before a walk counts as stuck")
    stall_move_m: float = Field(0.08, gt=0.0, description="m of travel that counts as progress")
    stall_turn_rad: float = Field(0.3, gt=0.0, description="rad of turning that counts as progress")
    stall_backoff_m: float = Field(0.2, ge=0.0, description="m a stuck walk backs straight off (the way it came in)")


class OdometryConfig(_Section):
    """Depth odometry: kiss-icp on the forward depth view, fused with leg/IMU odometry (docs/odometry.md)."""

    # The defaults are the set chosen on the odometry bench by drift against cost (docs/odometry.md,
    # "Cost vs drift"). The slower set they were chosen against (10 Hz, 6 points per voxel, 100 iterations,
    # 1e-4) is talk2escape/assets/configs/odometry_10hz.yaml.
    rate_hz: float = Field(5.0, gt=0.0, description="Hz of simulated time at which forward frames are registered")
    frame_latency_s: float = Field(0.0, ge=0.0, le=0.5, description="s from a frame's capture to its time stamp (0 when "
                                   "the driver stamps capture time; the simulator stamps grab time: its camera latency)")
    # point cloud (perception/pointcloud.py)
    min_range: float = Field(0.3, ge=0.0, description="m from the optical centre")
    max_range: float = Field(5.0, gt=0.0, description="m; depth noise grows with z^2, far points hurt")
    stride: int = Field(2, ge=1, description="pixel stride in u and v of the depth frame (camera.depth_width)")
    cloud_voxel: float = Field(0.03, ge=0.0, description="m, voxel downsampling before kiss-icp (0: off)")
    depth_median: Literal[0, 3, 5] = Field(5, description="median filter on the depth image (0: off); cuts range noise ~4x")
    floor_clearance: float | None = Field(0.12, description="m; drop points lower than this above the floor (gravity-"
                                          "aligned through the leg/IMU attitude); None keeps the floor")
    # kiss-icp
    voxel_size: float = Field(0.04, gt=0.0, description="m, kiss-icp map voxel")
    source_voxel_scale: float = Field(2.0, gt=0.0, description="ICP source voxel / voxel_size (kiss-icp: 1.5); "
                                      "the registration's cost grows with the source points")
    max_points_per_voxel: int = Field(3, ge=1, description="3 gave the same bench drift, with fewer neighbours to search")
    initial_threshold: float = Field(0.3, gt=0.0, description="m, kiss-icp adaptive threshold before it has samples")
    min_motion_th: float = Field(0.01, ge=0.0, description="m, model deviations below this do not update the threshold")
    fixed_threshold: float | None = Field(None, gt=0.0, description="m; set to disable the adaptive threshold")
    max_iterations: int = Field(20, ge=1, description="ICP iterations per frame at most")
    # 1e-3 instead of kiss-icp's 1e-4: a 4x cheaper registration (29 vs 112 ms CPU per frame) at the same
    # bench drift (docs/odometry.md, "Cost vs drift")
    convergence: float = Field(1e-3, gt=0.0)
    # one thread: kiss-icp's parallel reductions are not deterministic (two registrations of the same
    # frames differ in the last bits with 2 threads, and closed loops amplify that), so more threads
    # would make runs and campaigns unrepeatable
    threads: int = Field(1, ge=0, description="kiss-icp threads (0: all cores; not repeatable above 1)")
    grid_jitter: bool = False  # hand kiss-icp each cloud in a randomly turned/shifted frame (see docs/odometry.md)
    # degenerate frames
    min_points: int = Field(200, ge=1, description="fewer points after filtering: skip the frame")
    max_speed: float = Field(1.5, gt=0.0, description="m/s; an ICP step implying more is a jump no Go2 can make")
    max_yaw_rate: float = Field(3.0, gt=0.0, description="rad/s; likewise for turning")
    gate_chi2: float = Field(60.0, gt=0.0, description="Mahalanobis gate of the ICP step against the prediction")
    reset_after_rejections: int = Field(1, ge=1, description="rejected registrations in a row (jump or inconsistent) "
                                        "after which the kiss-icp map is rebuilt; a rejected frame never enters the map")
    # EKF (planar x, y, yaw + leg scale + yaw-rate bias; ICP position anchored in its map, ICP yaw as steps)
    leg_trans_noise: float = Field(0.05, gt=0.0, description="std of leg translation, per m travelled")
    leg_yaw_noise: float = Field(0.01, gt=0.0, description="std of leg/IMU yaw, per rad turned (gyro scale)")
    leg_yaw_rate_noise: float = Field(0.002, ge=0.0, description="rad/sqrt(s), white yaw noise of the IMU")
    icp_trans_noise: float = Field(0.01, gt=0.0, description="std of kiss-icp's map-anchored position, per m since the seed")
    icp_trans_floor: float = Field(0.01, gt=0.0, description="m, std of kiss-icp's map-anchored position near the seed")
    icp_yaw_noise: float = Field(0.002, gt=0.0, description="rad, std of an ICP step's yaw")
    icp_yaw_scale_noise: float = Field(0.05, ge=0.0, description="std of an ICP step's yaw per rad turned (noisy "
                                       "depth makes ICP under-rotate in turns)")
    reanchor_distance: float = Field(20.0, gt=0.0, description="m of ICP travel after which its map-anchored position "
                                     "is re-referenced (long baselines carry heading: 5 m cost 0.6 deg on the bench)")
    estimate_leg_bias: bool = True  # estimate the leg scale error and the gyro yaw-rate bias online
    scale_walk: float = Field(0.002, ge=0.0, description="1/sqrt(s), random walk of the leg scale correction")
    bias_walk: float = Field(0.0005, ge=0.0, description="rad/s/sqrt(s), random walk of the yaw-rate bias")
    scale_prior: float = Field(0.1, gt=0.0, description="std of the initial leg scale correction")
    bias_prior: float = Field(0.01, gt=0.0, description="rad/s, std of the initial yaw-rate bias")


class NavigationConfig(_Section):
    """The zero-shot navigation agent and its asynchronous waypoint loop."""

    agent: Literal["navgpt", "mapgpt", "gta"] = "navgpt"
    # Chain-of-Thought: the prompt asks for step-by-step reasoning before the action (every agent)
    reasoning: Literal["none", "cot"] = "none"
    max_steps: int = Field(25, ge=1, description="reasoning steps before the episode ends")
    step_timeout_s: float = Field(15.0, gt=0.0, description="s of simulated time to reach one waypoint")
    # a run folder whose moves this run repeats: the recorded waypoint (and path) of every walking step, carried
    # from that run's odometry frame into this one's by their first steps' starts (how a validation re-runs a robot
    # run, with mllm.replay_order=sequence; None: waypoints come from the answers)
    replay_moves_from: str | None = None
    while_thinking: Literal["hold", "continue"] = "hold"  # robot behaviour while the MLLM call runs
    depth_odometry: bool = True  # fuse kiss-icp depth odometry into the pose estimate
    settle_s: float = Field(1.0, ge=0.0, description="s of standing before the first step")
    max_step_m: float = Field(3.0, gt=0.0, description="m of path per waypoint")
    topo_merge_m: float = Field(0.5, gt=0.0, description="delta: visited places closer than this merge")
    max_wall_s: float = Field(1800.0, gt=0.0, description="s of wall time before an episode is abandoned")


class BridgeConfig(_Section):
    """``t2e sim serve``: the MuJoCo Go2 and its payload as a DDS peer that looks like the real robot."""

    rate_hz: float = Field(500.0, gt=0.0, le=1000.0, description="rt/lowstate rate in simulated time, paced to real time")
    move_timeout_s: float = Field(1.0, gt=0.0, description="s after the last sport Move before the robot stops by itself")
    sportmodestate_hz: float = Field(100.0, gt=0.0, description="rt/sportmodestate rate")
    truth_hz: float = Field(50.0, gt=0.0, description="rate of the sim-only ground-truth topic")
    frame_rate_hz: float = Field(10.0, gt=0.0, description="payload camera frames per second")
    servo_rate_hz: float = Field(100.0, gt=0.0, description="payload servo state rate")
    damping_kd: float = Field(3.0, ge=0.0, description="N m s/rad of the sport service's Damp (joint damping)")
    stand_down_time: float = Field(1.2, gt=0.0, description="s of the StandDown joint interpolation")
    spin_s: float = Field(0.0003, ge=0.0, description="s of busy wait before each tick's deadline (sleep overshoot)")
    cmd_poll_s: float = Field(5e-5, gt=0.0, description="s between looks for the controller's rt/lowcmd while a tick "
                              "waits for it (finer: a shorter round trip, more CPU)")
    lockstep_wait_s: float = Field(0.0, ge=0.0, le=1.0, description="s a physics step may wait past its deadline "
                                   "for the controller's answer to the last state (0: free-running, as the real "
                                   "robot is). Above 0 the simulation slows down for a late controller instead of "
                                   "holding its last command (a lockstep simulator, as CARLA's synchronous mode): "
                                   "the physics a loaded machine's controller sees stays the physics of an on-time "
                                   "one; the summary reports the waits and the real-time factor")
    motor_ambient_c: float = Field(32.0, description="deg C of an idle motor")
    motor_heating_c_per_nm2: float = Field(0.03, ge=0.0, description="steady-state deg C per (N m)^2 of torque")
    battery_soc: int = Field(90, ge=0, le=100, description="% reported in LowState.bms_state")
    battery_v: float = Field(28.8, gt=0.0, description="V reported in LowState.power_v")
    nice: int = Field(-10, ge=-20, le=19, description="process priority while serving (needs root; the physics loop "
                      "is a soft real-time loop on a shared machine)")
    realtime_priority: int = Field(20, ge=0, le=99, description="SCHED_FIFO priority of the serving threads (needs "
                                   "root; 0: normal scheduling): keeps the 500 Hz deadlines on a loaded machine")
    stop_lowstate_at_s: float | None = Field(None, gt=0.0, description="fault test: stop publishing rt/lowstate at "
                                             "this simulated time (a robot whose state went stale)")
    stop_lowstate_after_s: float | None = Field(None, gt=0.0, description="fault test: stop publishing rt/lowstate "
                                                "this many s of simulated time after the first applied rt/lowcmd")
    push_after_s: float | None = Field(None, gt=0.0, description="fault test: push the trunk sideways this many s of "
                                       "simulated time after the first applied rt/lowcmd (knocks the robot over)")
    push_force_n: float = Field(400.0, ge=0.0, description="N of the fault test's push (along +y of the world)")
    push_duration_s: float = Field(0.2, gt=0.0, description="s of the fault test's push")


class DeployConfig(_Section):
    """``t2e deploy`` and the Unitree Go2 driver: loop rate, pre-flight limits, the safety watchdog."""

    mode: Literal["lowlevel", "sport"] = "lowlevel"  # lowlevel: our MPC over rt/lowcmd; sport: SportClient.Move
    rate_hz: float = Field(500.0, gt=0.0, le=1000.0, description="leg control loop rate (the Go2's rt/lowstate rate)")
    navigation_rate_hz: float = Field(100.0, gt=0.0, le=500.0, description="rate of the navigation process's loop "
                                      "(tracker, odometry, velocity commands); the legs run at rate_hz elsewhere")
    stale_state_s: float = Field(0.05, gt=0.0, description="s without a fresh rt/lowstate before the controller's "
                                 "watchdog damps")
    link_timeout_s: float = Field(0.5, gt=0.0, description="s without a fresh rt/lowstate before the navigation "
                                  "process counts the robot as lost (its own GIL-heavy work must not trip it)")
    min_state_rate_hz: float = Field(400.0, ge=0.0, description="pre-flight: rt/lowstate must arrive at least this fast")
    preflight_window_s: float = Field(1.0, gt=0.0, description="s over which pre-flight measures rt/lowstate")
    max_motor_temperature_c: float = Field(70.0, description="pre-flight and watchdog limit")
    min_battery_soc: int = Field(20, ge=0, le=100, description="% below which pre-flight refuses to start")
    max_tilt_rad: float = Field(0.8, gt=0.0, description="roll or pitch beyond which the watchdog damps (a fall)")
    auto_recover: bool = Field(False, description="after a fall, the recovery stand (roll onto the belly, fold the "
                               "legs, stand up) and the run goes on, instead of damping to the end (--auto-recover)")
    recovery_timeout_s: float = Field(15.0, gt=0.0, description="s a fallen robot may take to stand again before the "
                                      "run ends as a fall (with auto_recover)")
    max_joint_velocity: float = Field(30.0, gt=0.0, description="rad/s of any leg joint beyond which the watchdog damps")
    limit_debounce_s: float = Field(0.01, ge=0.0, description="s a joint must stay past its velocity or torque "
                                    "limit before the watchdog damps (a contact impulse lasts one sample)")
    max_torque_ratio: float = Field(1.1, gt=0.0, description="|tau_est| beyond this share of the motor limit: damp")
    shove_accel: float = Field(10.0, gt=0.0, description="m/s^2 of horizontal IMU acceleration that, held for "
                               "shove_hold_s, means the trunk is being shoved: with --auto-recover the joint "
                               "limits then wait (a 400 N push swings the legs past 30 rad/s before the trunk "
                               "tips 0.5 rad; walking stays under 12 m/s^2 over any 20 ms, in simulation)")
    shove_hold_s: float = Field(0.05, gt=0.0, description="s the shove acceleration must hold (a foot impact is shorter)")
    shove_grace_s: float = Field(1.0, ge=0.0, description="s after a shove the joint limits stay off (--auto-recover)")
    max_estimate_speed: float = Field(3.0, gt=0.0, description="m/s of the estimated base beyond which the estimator "
                                      "counts as diverged")
    estimate_speed_hold_s: float = Field(0.3, ge=0.0, description="s the estimate must stay past max_estimate_speed "
                                         "(a push or a fall is that fast for a moment; a diverged estimate stays)")
    damping_kd: float = Field(3.0, ge=0.0, description="N m s/rad of the watchdog's joint damping (kp 0)")
    sport_move_hz: float = Field(50.0, gt=0.0, description="rate of SportClient.Move calls (both modes drive a sport "
                                 "service: the Go2's own, or our controller process)")
    release_timeout_s: float = Field(10.0, gt=0.0, description="s to release the sport service before giving up")
    stand_up_timeout_s: float = Field(6.0, gt=0.0, description="s for the stand-up before the run is refused")
    payload_timeout_s: float = Field(3.0, gt=0.0, description="s to wait for the payload topics")
    sit_down: bool = True  # lie down at the end of a run
    swing_damping_on_board: bool = True  # the controller process sets locomotion.swing_joint_damping
    nice: int = Field(-10, ge=-20, le=19, description="process priority of the control loop (needs root)")
    navigation_nice: int = Field(-5, ge=-20, le=19, description="process priority of the navigation process in low "
                                 "level (its 100 Hz tracker): under the controller's real-time threads, above "
                                 "logging, rendering and whatever else shares the machine (needs root)")
    realtime_priority: int = Field(20, ge=0, le=99, description="SCHED_FIFO priority of the leg controller's threads "
                                   "(needs root; 0: normal scheduling)")


class ConsoleConfig(_Section):
    """The web console (``--human web``, ``t2e console``). The access token is never a field here: it would
    be written into the run folder's config.yaml (``--console-token`` or T2E_CONSOLE_TOKEN instead)."""

    host: str = Field("127.0.0.1", description="address the console binds; any non-loopback one requires the token")
    port: int = Field(8765, ge=0, le=65535, description="TCP port (0: any free port, printed at start)")
    poll_window_s: float = Field(0.0, ge=0.0, description="s each step's human-trigger poll waits for a Halt "
                                 "(0: the supervisor watches the live page and presses Halt whenever they see fit)")
    max_answer_chars: int = Field(500, ge=1, le=4000, description="longest hint a page may send")
    state_period_s: float = Field(0.2, gt=0.0, description="wall s between live-state broadcasts")


class PayloadConfig(_Section):
    """The servo camera on the robot: its drivers and how ``t2e payload serve`` publishes it over DDS."""

    servo_port: str = Field("/dev/ttyUSB0", description="serial device of the Dynamixel bus (U2D2)")
    servo_id: int = Field(1, ge=0, le=252)
    baud: int = Field(57600, gt=0, description="Dynamixel bus baud rate (the XM430's factory default)")
    servo_direction: Literal[1, -1] = Field(1, description="-1 for a servo mounted horn down")
    camera_width: int = Field(640, ge=16, le=4096, description="RealSense colour and depth resolution")
    camera_height: int = Field(480, ge=16, le=4096)
    camera_fps: int = Field(30, gt=0, description="RealSense stream rate")
    camera_serial: str | None = Field(None, description="pick one RealSense by serial number")
    frame_rate_hz: float = Field(10.0, gt=0.0, description="frames published on rt/t2e/payload/frame")
    servo_rate_hz: float = Field(100.0, gt=0.0, description="servo state published on rt/t2e/payload/servo_state")
    clock: Literal["lowstate", "host"] = Field(
        "lowstate", description="stamps from the robot's rt/lowstate tick, or the onboard computer's clock")
    tick_s: float = Field(0.001, gt=0.0, description="s per LowState tick (the robot clock)")


class RunConfig(_Section):
    seed: int = 0
    robot: RobotConfig = RobotConfig()
    servo: ServoConfig = ServoConfig()
    camera: CameraConfig = CameraConfig()
    sim: SimConfig = SimConfig()
    world: WorldConfig = WorldConfig()
    locomotion: LocomotionConfig = LocomotionConfig()
    faults: FaultConfig = FaultConfig()
    tracker: TrackerConfig = TrackerConfig()
    navigation: NavigationConfig = NavigationConfig()
    dialogue: DialogueConfig = DialogueConfig()
    mllm: MllmConfig = MllmConfig()
    odometry: OdometryConfig = OdometryConfig()
    bridge: BridgeConfig = BridgeConfig()
    deploy: DeployConfig = DeployConfig()
    payload: PayloadConfig = PayloadConfig()
    console: ConsoleConfig = ConsoleConfig()
    mjx: MjxConfig = MjxConfig()

    # ---- persistence -------------------------------------------------------------------------
    def save(self, folder: str | Path) -> Path:
        """Write ``config.yaml`` into ``folder`` (created if needed) and return its path."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "config.yaml"
        path.write_text(yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "RunConfig":
        """Read a YAML file (a run folder's ``config.yaml`` or a hand-written one)."""
        path = Path(path)
        if path.is_dir():
            path = path / "config.yaml"
        return cls.from_dict(read_yaml(path, "configuration", ConfigError), source=str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "config") -> "RunConfig":
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise ConfigError(_explain(exc, source)) from None

    def with_overrides(self, overrides: dict[str, Any]) -> "RunConfig":
        """Return a copy with dotted-key overrides applied, e.g. ``{"camera.width": 640}``."""
        data = self.model_dump(mode="json")
        for key, value in overrides.items():
            node = data
            parts = key.split(".")
            for part in parts[:-1]:
                if part not in node or not isinstance(node[part], dict):
                    raise ConfigError(f"override {key!r}: no section {part!r}")
                node = node[part]
            if parts[-1] not in node:
                raise ConfigError(f"override {key!r}: unknown field {parts[-1]!r}")
            node[parts[-1]] = value
        return RunConfig.from_dict(data, source="overrides")


def read_yaml(path: Path, what: str, error: type[Exception]) -> dict:
    """A YAML mapping from ``path``; ``error`` naming the file when it is missing or not YAML."""
    try:
        return yaml.safe_load(Path(path).read_text()) or {}
    except FileNotFoundError:
        raise error(f"{path}: no such {what} file") from None
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML: {exc}") from None


class ConfigError(ValueError):
    """A configuration file or override is wrong; the message names the field."""


def _explain(exc: ValidationError, source: str) -> str:
    lines = [f"{source}: invalid configuration"]
    for err in exc.errors():
        where = ".".join(str(p) for p in err["loc"]) or "<root>"
        lines.append(f"  {where}: {err['msg']}")
    return "\n".join(lines)


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> RunConfig:
    cfg = RunConfig.load(path) if path else RunConfig()
    return cfg.with_overrides(overrides) if overrides else cfg
