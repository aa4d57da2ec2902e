"""The reality stand-in: a simulated Go2 that differs from the nominal model the controller knows.

``t2e sim serve --reality FILE.yaml`` (or ``--reality random:SEED``) builds the bridge's robot from a *reality*:
motors weaker or stronger than their datasheet, commands that arrive late, a torque that lags, joints with
other friction, a payload the controller was not told about, a biased gyroscope; and its world keys put persons,
glass doors and mirrors into the bridge's world. The controller on the other side of DDS (``t2e deploy``) only
ever sees the robot's behaviour and its camera's images, never these values: the bridge logs that a reality is
loaded and writes the values only to ``--reality-out PATH`` (for a benchmark that needs the truth afterwards).
Every key is optional; an absent key is the nominal robot (``RobotConfig``'s default) in the nominal world.

Keys and their plausible ranges (what :func:`random_reality` draws from, uniformly)
-----------------------------------------------------------------------------------

=======================  =====================  ==========================================================
key                      plausible range        where it comes from
=======================  =====================  ==========================================================
motor_strength           0.85 - 1.10, per motor Go2 datasheet: 23.7 N m peak joint torque (hip, thigh; 45.4
                                                N m knee); the torque constant spreads ~+-10 % from motor to
                                                motor and falls as a motor warms, so a motor gives 0.85-1.10
                                                of what its board commands. Drawn per motor (12, Unitree order)
command_latency_s        0 - 0.020 s            rt/lowcmd over DDS (Ethernet or loopback, ~0.1-2 ms), the main
                                                board's relay to the motor boards (RS-485 at 1 kHz, 1-2 ms) and
                                                a loaded onboard computer's scheduling: measured round trips
                                                are a few ms, 20 ms the bad end. Rounded to the 2 ms tick
actuator_lag_s           0 - 0.001 s            not on any datasheet (an assumption): the PMSM's electrical
                                                time constant L/R (~0.1-1 ms) behind the driver's current
                                                loop; the motor boards' 40 kHz current loop leaves no more
joint_damping            0.1 - 0.6 N m s/rad    the identified 0.2 of RobotConfig, x0.5-3: gearbox viscous
                                                friction varies with grease temperature and wear. One value
                                                for all joints (the same grease at the same temperature; a
                                                file may still give 12)
joint_armature           0.01 - 0.04 kg m^2     reflected rotor inertia (J_rotor x gear ratio^2, gear 6.33 on
                                                the Go2's hip and thigh): Menagerie's Go2 uses 0.01, the
                                                identified nominal is 0.02
joint_frictionloss       0.05 - 0.5 N m         the identified 0.2, x0.25-2.5 (gearbox Coulomb friction, cold
                                                or worn)
payload_mass_kg          0 - 2 kg               what is strapped to the trunk and not in the model (onboard
                                                computer, battery pack, cables); the Go2 carries ~7 kg
payload_com_offset_m     +-0.05 m per axis      where that mass sits from the trunk's CoM (trunk frame)
foot_friction            0.5 - 1.0              rubber feet on dry floors (tile ~0.6, wood ~0.7, carpet ~1.0;
                                                the nominal is 0.8); wet or polished floors are the faults'
                                                slip patches, not a reality
imu_gyro_bias_rad_s      |b| <= 0.02 rad/s      a BMI088-class MEMS gyro's zero-rate offset (up to +-1 deg/s
                                                = 0.017 rad/s before calibration; see sim/faults.py): a random
                                                direction, the magnitude uniform in [0, 0.02]
=======================  =====================  ==========================================================

World keys (the bridge's world, not its robot: they go into the scene, never into ``RunConfig``)
----------------------------------------------------------------------------------------------------

=======================  =====================  ==========================================================
key                      random draw            what is simulated
=======================  =====================  ==========================================================
people                   0 (p 0.5), 1 (p 0.3),  0-4 persons (capsules 0.25 m x 1.70 m, 70 kg, label
                         2 (p 0.2)              ``person``) walking seeded closed tours between the rooms at
                                                0.8-1.4 m/s (uniform per person; ~1.2 m/s is the adult indoor
                                                pace), pausing 1-4 s in each room, 0.10 m clear of walls and
                                                blocking furniture; seen in RGB, depth and labels; they push
                                                the robot by real contact (up to 200 N, then they wait).
                                                sim/worlds/people.py
reflective               true (p 0.5)           glass doors: two doorways hold an open all-glass leaf, a
                                                physical box the depth camera looks through (depth and
                                                labels read what is behind it; the RGB shows a tinted pane);
                                                mirrors: the house's own (over the basins) and two full-length
                                                wall mirrors, whose pixels' depth is the reflected scene's
                                                (mirror distance + the reflected ray's way to a wall or the
                                                floor; 0 where it finds none within depth_max).
                                                sim/worlds/reflective.py
world_seed               the reality's seed     seeds the persons' tours and where the glass and the mirrors
                                                go (absent: 0), together with the house's own seed
=======================  =====================  ==========================================================

Both need a floor plan: on a house world (``--world house``, ``--episode ID``) they are simulated; on a world
without one (``empty``, ``demo_room``, ``open_room``, ``corridor``; the identification bench runs on ``empty``)
a key is skipped and the bridge logs one line saying so (there are no rooms to walk between, no doorways and
walls to put glass and mirrors into). ``random_reality(seed, world=False)`` draws the robot keys only; with
``world=True`` (what ``random:SEED`` means) the world keys come from a stream of their own, so the robot keys
of a seed are the same either way.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from talk2escape.config import GyroBias, JointDamping, MotorStrength, PayloadOffset, RunConfig

if TYPE_CHECKING:  # the scene's side (MuJoCo, grids) loads only when a world key is used
    from talk2escape.sim.worlds.reality_world import WorldReality

RANDOM_PREFIX = "random:"

# key: (low, high) of random_reality's uniform draw (the module docstring's table)
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "motor_strength": (0.85, 1.10),
    "command_latency_s": (0.0, 0.020),
    "actuator_lag_s": (0.0, 0.001),
    "joint_damping": (0.1, 0.6),
    "joint_armature": (0.01, 0.04),
    "joint_frictionloss": (0.05, 0.5),
    "payload_mass_kg": (0.0, 2.0),
    "payload_com_offset_m": (-0.05, 0.05),
    "foot_friction": (0.5, 1.0),
    "imu_gyro_bias_rad_s": (0.0, 0.02),  # the bias vector's magnitude
}

# the keys that go into RunConfig.robot (the rest are world keys)
ROBOT_KEYS = ("motor_strength", "command_latency_s", "actuator_lag_s", "joint_damping", "joint_armature",
              "joint_frictionloss", "payload_mass_kg", "payload_com_offset_m", "foot_friction", "imu_gyro_bias_rad_s")
WORLD_KEYS = ("people", "reflective", "world_seed")
# random_reality's draws of the world keys (the module docstring's second table)
PEOPLE_DRAW = {0: 0.5, 1: 0.3, 2: 0.2}  # persons: probability
REFLECTIVE_DRAW = 0.5  # probability of glass doors and mirrors


class RealityError(ValueError):
    """A reality file or spec is wrong; the message is one line naming the file and the key."""


class Reality(BaseModel):
    """How the simulated robot differs from the nominal one. ``None``: nominal (``RobotConfig``'s default)."""

    model_config = ConfigDict(extra="forbid")

    motor_strength: MotorStrength | None = Field(None, description="torque produced / torque commanded (one, or 12 "
                                                 "in Unitree motor order)")
    command_latency_s: float | None = Field(None, ge=0.0, le=0.1, description="s until a LowCmd takes effect")
    actuator_lag_s: float | None = Field(None, ge=0.0, le=0.05, description="s, first-order motor torque lag")
    joint_damping: JointDamping | None = Field(None, description="N m s/rad (one, or 12 in Unitree motor order)")
    joint_armature: float | None = Field(None, ge=0.0, le=1.0, description="kg m^2 reflected rotor inertia")
    joint_frictionloss: float | None = Field(None, ge=0.0, le=10.0, description="N m dry joint friction")
    payload_mass_kg: float | None = Field(None, ge=0.0, le=10.0, description="kg of extra mass on the trunk")
    payload_com_offset_m: PayloadOffset | None = Field(None, description="m from the trunk's CoM, trunk frame")
    foot_friction: float | None = Field(None, gt=0.0, le=3.0, description="sliding friction of the rubber feet")
    imu_gyro_bias_rad_s: GyroBias | None = Field(None, description="rad/s added to the reported gyroscope")
    people: int | None = Field(None, ge=0, le=4, description="persons walking between the rooms on seeded paths")
    reflective: bool | None = Field(None, description="glass doors the depth looks through, mirrors it reflects in")
    world_seed: int | None = Field(None, ge=0, description="seed of the persons' paths and of where glass and "
                                   "mirrors go (absent: 0)")

    def robot_overrides(self) -> dict[str, Any]:
        """The ``robot`` fields this reality sets."""
        return {k: getattr(self, k) for k in ROBOT_KEYS if getattr(self, k) is not None}

    def unsimulated(self) -> list[str]:
        """Keys set to something the simulator does not do (none: every key is simulated; a world key the world
        cannot hold is skipped by the scene, which says so: ``LiveWorld.notes``)."""
        return []

    def world_reality(self) -> WorldReality | None:
        """The world keys for the scene (``SimGo2(world_reality=...)``); None when they leave the world nominal."""
        from talk2escape.sim.worlds.reality_world import WorldReality

        wr = WorldReality(people=int(self.people or 0), reflective=bool(self.reflective), seed=int(self.world_seed or 0))
        return wr if wr.any else None

    def is_nominal(self) -> bool:
        return not self.model_dump(exclude_none=True)

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.model_dump(mode="json", exclude_none=True), sort_keys=False, default_flow_style=None,
                              width=120)


def _explain(exc: ValidationError, source: str) -> str:
    parts = []
    for err in exc.errors():
        key = ".".join(str(p) for p in err["loc"][:1]) or "<root>"
        if err["type"] == "extra_forbidden":
            parts.append(f"unknown key {key!r} (known: {', '.join((*ROBOT_KEYS, *WORLD_KEYS))})")
        else:
            msg = err["msg"].removeprefix("Value error, ")
            parts.append(f"{key}: {msg}")
    return f"{source}: invalid reality: " + "; ".join(dict.fromkeys(parts))


def reality_from_dict(data: Any, source: str = "reality") -> Reality:
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise RealityError(f"{source}: a reality is a mapping of keys to values, got {type(data).__name__}")
    try:
        return Reality.model_validate(dict(data))
    except ValidationError as exc:
        raise RealityError(_explain(exc, source)) from None


def load_reality(path_or_spec: str | Path | Mapping | Reality) -> Reality:
    """A reality from a YAML file, ``random:SEED`` (:func:`random_reality`), a mapping or a :class:`Reality`.
    Raises :class:`RealityError` (a ValueError) naming the file and the key on an unknown key or a bad value."""
    if isinstance(path_or_spec, Reality):
        return path_or_spec
    if isinstance(path_or_spec, Mapping):
        return reality_from_dict(path_or_spec)
    spec = str(path_or_spec)
    if spec.startswith(RANDOM_PREFIX):
        raw = spec[len(RANDOM_PREFIX):]
        try:
            seed = int(raw)
        except ValueError:
            raise RealityError(f"{spec}: random:SEED needs an integer seed, got {raw!r}") from None
        if seed < 0:
            raise RealityError(f"{spec}: the seed must be >= 0")
        return random_reality(seed)
    path = Path(spec)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise RealityError(f"{path}: no such reality file") from None
    except OSError as exc:
        raise RealityError(f"{path}: cannot read the reality file ({exc.strerror or exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        raise RealityError(f"{path}: not valid YAML{at}") from None
    return reality_from_dict(data, str(path))


def random_reality(seed: int, world: bool = True) -> Reality:
    """A reality drawn uniformly from the plausible ranges of the module docstring (reproducible by ``seed``);
    ``world``: the world keys too (their own stream: the robot keys do not depend on it)."""
    rng = np.random.default_rng([0x7EA1, int(seed)])

    def u(key: str, n: int | None = None, digits: int = 4):
        lo, hi = PLAUSIBLE[key]
        x = rng.uniform(lo, hi, size=n)
        return [round(float(v), digits) for v in x] if n else round(float(x), digits)

    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    bias = direction * rng.uniform(*PLAUSIBLE["imu_gyro_bias_rad_s"])
    world_keys = {}
    if world:
        wrng = np.random.default_rng([0x7EA1, 0x3011D, int(seed)])
        world_keys = {"people": int(wrng.choice(list(PEOPLE_DRAW), p=list(PEOPLE_DRAW.values()))),
                      "reflective": bool(wrng.random() < REFLECTIVE_DRAW), "world_seed": int(seed)}
    return Reality(
        motor_strength=u("motor_strength", 12),
        # whole 2 ms ticks: the simulated Go2 delays commands by whole ticks of its 500 Hz loop
        command_latency_s=round(round(u("command_latency_s") / 0.002) * 0.002, 3),
        actuator_lag_s=u("actuator_lag_s", digits=5),
        joint_damping=u("joint_damping"),
        joint_armature=u("joint_armature"),
        joint_frictionloss=u("joint_frictionloss"),
        payload_mass_kg=u("payload_mass_kg", digits=3),
        payload_com_offset_m=u("payload_com_offset_m", 3),
        foot_friction=u("foot_friction", digits=3),
        # truncated toward zero, so rounding never takes the magnitude past the bound
        imu_gyro_bias_rad_s=[float(np.trunc(b * 1e5) / 1e5) for b in bias],
        **world_keys,
    )


def apply_reality(cfg: RunConfig, reality: Reality | None) -> RunConfig:
    """A copy of ``cfg`` whose ``robot`` section carries ``reality`` (for the bridge process only: the controller's
    configuration must stay nominal)."""
    if reality is None:
        return cfg
    data = cfg.model_dump(mode="json")
    data["robot"].update(reality.model_dump(mode="json", include=set(reality.robot_overrides())))
    return RunConfig.from_dict(data, source="reality")


EXAMPLE_YAML = """\
# A reality for `t2e sim serve --reality FILE.yaml`: how the simulated Go2 differs from the nominal model the
# controller knows. Every key is optional (absent: nominal). The deploy side never sees these values; pass
# `--reality-out PATH` to have the bridge write them down for a benchmark. Plausible ranges and where they
# come from: talk2escape/sim/reality.py (`t2e sim reality --random SEED` draws one from them).

# torque produced / torque commanded: one value, or 12 in Unitree motor order
# (FR hip thigh calf, FL hip thigh calf, RR ..., RL ...); plausible 0.85-1.10
motor_strength: [0.95, 0.92, 0.97, 1.02, 0.98, 0.9, 0.96, 1.05, 0.93, 1.0, 0.94, 0.99]
# s between a LowCmd's arrival and its effect (DDS + motor boards); rounded to 2 ms ticks; plausible 0-0.020
command_latency_s: 0.006
# s, first-order time constant of the motor torque behind the board's torque law; plausible 0-0.001
actuator_lag_s: 0.001
# N m s/rad viscous joint friction: one value or 12 (Unitree order); plausible 0.1-0.6 (nominal 0.2)
joint_damping: 0.3
# kg m^2 reflected rotor inertia; plausible 0.01-0.04 (nominal 0.02)
joint_armature: 0.025
# N m dry joint friction; plausible 0.05-0.5 (nominal 0.2)
joint_frictionloss: 0.25
# kg strapped to the trunk that the controller does not know of, and where it sits from the trunk's CoM
# (m, trunk frame: x forward, y left, z up); plausible 0-2 kg, +-0.05 m per axis
payload_mass_kg: 1.0
payload_com_offset_m: [-0.03, 0.0, 0.04]
# sliding friction of the feet on the floor; plausible 0.5-1.0 (nominal 0.8)
foot_friction: 0.7
# rad/s the gyroscope reports when the trunk does not turn; plausible |b| <= 0.02
imu_gyro_bias_rad_s: [0.002, -0.003, 0.005]

# world keys (simulated on a house world: --world house or --episode ID; skipped, with a log line, elsewhere):
# people: 0-4 persons walking between the rooms on seeded paths at 0.8-1.4 m/s, seen by the camera (label
# "person") and pushing the robot when they walk into it
people: 0
# reflective: two doorways hold an open glass door the depth camera looks through, and mirrors (the house's own
# and two on the walls) show the reflected scene's depth
reflective: false
# world_seed: seeds the persons' paths and where glass and mirrors go (absent: 0)
world_seed: 0
"""
