"""Episodes in the R2R-CE (VLN-CE) JSON format, and the habitat <-> MuJoCo frame conversion.

File format (as VLN-CE reads it)::

    {"episodes": [{"episode_id": 1, "trajectory_id": 4, "scene_id": "t2e/house_s0007",
                   "start_position": [x, y, z], "start_rotation": [x, y, z, w],
                   "goals": [{"position": [x, y, z], "radius": 3.0}],
                   "reference_path": [[x, y, z], ...],
                   "instruction": {"instruction_text": "..."},
                   "info": {"geodesic_distance": 9.3}}, ...]}

plus ``<name>_gt.json.gz``: ``{"<episode_id>": {"locations": [[x, y, z], ...], ...}}`` -- the dense
shortest-path follower positions that VLN-CE's nDTW uses as reference. All positions in both files are
in **habitat coordinates**.

Coordinate convention
---------------------
Habitat is y-up: x right, y up, -z forward (the agent looks along its local -z). MuJoCo/talk2escape is
z-up with the robot's local x forward, y left. We map

    ours = (x_h, -z_h, y_h)        habitat = (x_o, z_o, -y_o)

i.e. a +90 degree rotation about x (``M`` below, det +1). Floor-level positions have y_h = z_o = 0.
Orientations: a habitat agent rotation ``q_h`` (local -z forward, y up) becomes our body rotation
``R_o = M R_h B^-1`` where ``B`` maps the habitat body axes onto ours (forward -z_h -> x_o, left
-x_h -> y_o, up y_h -> z_o). A habitat yaw ``theta`` about +y (quaternion [0, sin(theta/2), 0,
cos(theta/2)]) is our yaw ``psi = theta + pi/2`` about +z: habitat's unrotated agent faces -z_h, which
is our +y.

Episodes keep the file's numbers untouched (so foreign files round-trip); use the ``*_ours`` helpers
for MuJoCo-frame values and :meth:`Episode.from_ours` to build one from MuJoCo-frame values.

Scene ids: ``t2e/<world>_s<seed>`` (e.g. ``t2e/house_s0007``) names a talk2escape world,
``WorldConfig(name="house", seed=7)``. Anything else (e.g. ``mp3d/<scan>/<scan>.glb``) loads fine as
an episode but :func:`scene_world_config` raises :class:`UnknownSceneError`.
"""

from __future__ import annotations

import gzip
import json
import math
import re
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from scipy.spatial.transform import Rotation

from talk2escape.config import WorldConfig

SUCCESS_RADIUS = 3.0

# ours = M @ habitat (positions and world-frame vectors)
M_HAB_TO_OURS = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
# our body axes from habitat body axes: x_o = -z_h, y_o = -x_h, z_o = y_h
B_HAB_TO_OURS = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


class EpisodeFormatError(ValueError):
    """An episode file or field is malformed; the message names the file and field."""


class UnknownSceneError(LookupError):
    """The scene id does not name a world that can be built here."""


# ---- coordinate conversion ------------------------------------------------------------------------

def habitat_to_ours(p: Sequence[float] | np.ndarray) -> np.ndarray:
    """Habitat (x, y-up, z) position(s) (3,) or (N, 3) -> ours (x, y, z-up)."""
    a = np.asarray(p, dtype=float)
    return a @ M_HAB_TO_OURS.T


def ours_to_habitat(p: Sequence[float] | np.ndarray) -> np.ndarray:
    """Our position(s) (3,)/(N, 3), or floor points (2,)/(N, 2) with z = 0, -> habitat."""
    a = np.asarray(p, dtype=float)
    if a.shape[-1] == 2:
        a = np.concatenate([a, np.zeros(a.shape[:-1] + (1,))], axis=-1)
    return a @ M_HAB_TO_OURS  # inverse of a rotation is its transpose


def habitat_rotation_to_ours(q_xyzw: Sequence[float]) -> np.ndarray:
    """Habitat agent rotation [x, y, z, w] -> our body rotation [x, y, z, w] (MuJoCo wants w first)."""
    r_h = Rotation.from_quat(np.asarray(q_xyzw, dtype=float))
    r_o = Rotation.from_matrix(M_HAB_TO_OURS) * r_h * Rotation.from_matrix(B_HAB_TO_OURS).inv()
    return r_o.as_quat()


def ours_rotation_to_habitat(q_xyzw: Sequence[float]) -> np.ndarray:
    r_o = Rotation.from_quat(np.asarray(q_xyzw, dtype=float))
    r_h = Rotation.from_matrix(M_HAB_TO_OURS).inv() * r_o * Rotation.from_matrix(B_HAB_TO_OURS)
    q = r_h.as_quat()
    return q if q[3] >= 0 else -q


def yaw_to_habitat_rotation(yaw: float) -> list[float]:
    """Our yaw (rad about +z, 0 = facing +x) -> habitat quaternion [x, y, z, w] about +y."""
    theta = yaw - math.pi / 2
    theta = math.atan2(math.sin(theta), math.cos(theta))
    q = [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)]
    return q if q[3] >= 0 else [-c for c in q]


def habitat_rotation_to_yaw(q_xyzw: Sequence[float]) -> float:
    """Heading of a habitat rotation as our yaw: direction of the agent's forward axis on the floor."""
    fwd_h = Rotation.from_quat(np.asarray(q_xyzw, dtype=float)).apply([0.0, 0.0, -1.0])
    fwd = habitat_to_ours(fwd_h)
    return float(math.atan2(fwd[1], fwd[0]))


# ---- scene ids --------------------------------------------------------------------------------------

_SCENE_RE = re.compile(r"^t2e/(?P<world>[a-z][a-z0-9_]*?)_s(?P<seed>\d+)$")


def scene_id_for(world: str, seed: int) -> str:
    return f"t2e/{world}_s{seed:04d}"


def scene_world_config(scene_id: str) -> WorldConfig:
    """``t2e/house_s0007`` -> ``WorldConfig(name="house", seed=7)``; other ids raise UnknownSceneError."""
    m = _SCENE_RE.match(scene_id)
    if not m:
        raise UnknownSceneError(
            f"scene {scene_id!r} is not a talk2escape world: only procedural scenes named "
            f"'t2e/<world>_s<seed>' (e.g. 't2e/house_s0007') can be built here. Scenes from other datasets "
            f"(Matterport3D/R2R-CE/RxR-CE .glb files) are licence-gated and not available; their episode "
            f"fields load, but they cannot be simulated."
        )
    return WorldConfig(name=m["world"], seed=int(m["seed"]))


# ---- the episode model ------------------------------------------------------------------------------

class _Loose(BaseModel):
    # files written by VLN-CE/RxR-CE carry extra fields (instruction_tokens, language, ...): keep them
    model_config = ConfigDict(extra="allow")


Vec3 = list[float]


def _check_vec(v: list[float], n: int, what: str) -> list[float]:
    if len(v) != n or not all(math.isfinite(float(c)) for c in v):
        raise ValueError(f"{what} must be {n} finite numbers, got {v!r}")
    return [float(c) for c in v]


class Goal(_Loose):
    position: Vec3
    radius: float = SUCCESS_RADIUS

    @field_validator("position")
    @classmethod
    def _pos(cls, v: list[float]) -> list[float]:
        return _check_vec(v, 3, "position")


class Instruction(_Loose):
    instruction_text: str


class Episode(_Loose):
    episode_id: int | str
    trajectory_id: int | str = 0
    scene_id: str
    start_position: Vec3
    start_rotation: list[float]  # [x, y, z, w], habitat frame
    goals: list[Goal] = Field(min_length=1)
    reference_path: list[Vec3] = Field(default_factory=list)
    instruction: Instruction
    info: dict[str, Any] = Field(default_factory=dict)

    @field_validator("start_position")
    @classmethod
    def _start(cls, v: list[float]) -> list[float]:
        return _check_vec(v, 3, "start_position")

    @field_validator("start_rotation")
    @classmethod
    def _rot(cls, v: list[float]) -> list[float]:
        v = _check_vec(v, 4, "start_rotation ([x, y, z, w])")
        n = math.sqrt(sum(c * c for c in v))
        if abs(n - 1.0) > 1e-3:
            raise ValueError(f"start_rotation must be a unit quaternion [x, y, z, w], norm is {n:.4f}")
        return v

    @field_validator("reference_path")
    @classmethod
    def _ref(cls, v: list[list[float]]) -> list[list[float]]:
        return [_check_vec(p, 3, f"reference_path[{i}]") for i, p in enumerate(v)]

    # ---- MuJoCo-frame views -----------------------------------------------------------------------
    @property
    def start_ours(self) -> np.ndarray:
        return habitat_to_ours(self.start_position)

    @property
    def start_yaw(self) -> float:
        return habitat_rotation_to_yaw(self.start_rotation)

    @property
    def goal_ours(self) -> np.ndarray:
        return habitat_to_ours(self.goals[0].position)

    @property
    def success_radius(self) -> float:
        return float(self.goals[0].radius)

    @property
    def reference_path_ours(self) -> np.ndarray:
        return habitat_to_ours(np.asarray(self.reference_path, dtype=float).reshape(-1, 3))

    @property
    def geodesic_distance(self) -> float | None:
        d = self.info.get("geodesic_distance")
        return None if d is None else float(d)

    @property
    def text(self) -> str:
        return self.instruction.instruction_text

    def world_config(self) -> WorldConfig:
        """The world this episode runs in; raises :class:`UnknownSceneError` for foreign scenes."""
        return scene_world_config(self.scene_id)

    @classmethod
    def from_ours(
        cls,
        episode_id: int | str,
        scene_id: str,
        start_xy: Sequence[float],
        start_yaw: float,
        goal_xy: Sequence[float],
        reference_xy: Iterable[Sequence[float]],
        instruction: str,
        geodesic_distance: float,
        trajectory_id: int | str | None = None,
        radius: float = SUCCESS_RADIUS,
        info: dict[str, Any] | None = None,
    ) -> "Episode":
        """Build an episode from MuJoCo-frame floor points (x, y) and a yaw."""
        ref = [_r(ours_to_habitat(p)) for p in reference_xy]
        return cls(
            episode_id=episode_id,
            trajectory_id=episode_id if trajectory_id is None else trajectory_id,
            scene_id=scene_id,
            start_position=_r(ours_to_habitat(start_xy)),
            start_rotation=[round(c, 8) for c in yaw_to_habitat_rotation(start_yaw)],
            goals=[Goal(position=_r(ours_to_habitat(goal_xy)), radius=radius)],
            reference_path=ref,
            instruction=Instruction(instruction_text=instruction),
            info={"geodesic_distance": round(float(geodesic_distance), 4), **(info or {})},
        )


def _r(v: np.ndarray, nd: int = 4) -> list[float]:
    # round and turn -0.0 into 0.0 so files are stable
    return [float(round(float(c), nd)) + 0.0 for c in v]


# ---- files ------------------------------------------------------------------------------------------

def _read_json(path: Path) -> Any:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise EpisodeFormatError(f"{path}: no such episode file") from None
    try:
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
        return json.loads(raw.decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise EpisodeFormatError(f"{path}: not valid (gzipped) JSON: {exc}") from None


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.dumps(obj, separators=(",", ":"), sort_keys=False).encode("utf-8")
    if path.name.endswith(".gz"):
        # mtime=0 and no file name: the same episodes always give the same bytes
        data = gzip.compress(data, compresslevel=9, mtime=0)
    path.write_bytes(data)


def gt_path_for(path: str | Path) -> Path:
    """``.../val.json.gz`` -> ``.../val_gt.json.gz`` (VLN-CE's naming)."""
    path = Path(path)
    name = path.name
    for ext in (".json.gz", ".json"):
        if name.endswith(ext):
            return path.with_name(name[: -len(ext)] + "_gt" + ext)
    raise EpisodeFormatError(f"{path}: episode files end in .json or .json.gz")


SHIPPED_SPLITS = ("default", "val_unseen", "rxr_val_unseen")  # talk2escape/assets/episodes/<name>/<name>.json.gz


def shipped_split_path(name: str) -> Path:
    """The file of a shipped split (``val_unseen``: 100 R2R-like episodes over houses 100-119;
    ``rxr_val_unseen``: 260 RxR-like episodes over houses 3000-3051; see docs/worlds.md)."""
    return DEFAULT_DATASET.parent.parent / name / f"{name}.json.gz"


def load_episodes(path: str | Path) -> list[Episode]:
    """Episodes from an R2R-CE file, or from a shipped split named by its name (``--data val_unseen``)."""
    path = Path(path)
    if not path.exists() and str(path) in SHIPPED_SPLITS:
        path = shipped_split_path(str(path))
    data = _read_json(path)
    if not isinstance(data, dict) or "episodes" not in data:
        raise EpisodeFormatError(f"{path}: expected a JSON object with a top-level 'episodes' list")
    if not isinstance(data["episodes"], list):
        raise EpisodeFormatError(f"{path}: 'episodes' must be a list")
    out = []
    for i, ep in enumerate(data["episodes"]):
        try:
            out.append(Episode.model_validate(ep))
        except ValidationError as exc:
            eid = ep.get("episode_id", "?") if isinstance(ep, dict) else "?"
            lines = [f"{path}: episodes[{i}] (episode_id {eid}) is invalid"]
            for err in exc.errors():
                where = ".".join(str(p) for p in err["loc"]) or "<root>"
                lines.append(f"  {where}: {err['msg']}")
            raise EpisodeFormatError("\n".join(lines)) from None
    return out


def load_gt(path: str | Path) -> dict[str, dict[str, Any]]:
    """The ``*_gt.json.gz`` mapping episode id (as a string) -> {"locations": [[x, y, z], ...], ...}."""
    path = Path(path)
    data = _read_json(path)
    if not isinstance(data, dict):
        raise EpisodeFormatError(f"{path}: expected a JSON object keyed by episode id")
    for k, v in data.items():
        if not isinstance(v, dict) or not isinstance(v.get("locations"), list):
            raise EpisodeFormatError(f"{path}: entry {k!r} has no 'locations' list")
    return data


def save_episodes(
    path: str | Path,
    episodes: Sequence[Episode],
    gt: dict[str, dict[str, Any]] | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write ``{"episodes": [...]}`` (gzipped if the name ends in .gz) and, if given, the gt file."""
    path = Path(path)
    ids = [str(e.episode_id) for e in episodes]
    if len(set(ids)) != len(ids):
        raise EpisodeFormatError(f"{path}: duplicate episode ids")
    _write_json(path, {"episodes": [e.model_dump(mode="json") for e in episodes], **(extra or {})})
    if gt is not None:
        missing = set(ids) - set(gt)
        if missing:
            raise EpisodeFormatError(f"{path}: gt has no entry for episode ids {sorted(missing)[:5]}")
        _write_json(gt_path_for(path), {k: gt[k] for k in ids})
    return path


def reference_locations(episode: Episode, gt: dict[str, dict[str, Any]] | None) -> np.ndarray:
    """The reference for nDTW in our frame: the gt ``locations`` if present, else ``reference_path``."""
    if gt is not None and str(episode.episode_id) in gt:
        return habitat_to_ours(np.asarray(gt[str(episode.episode_id)]["locations"], dtype=float).reshape(-1, 3))
    return episode.reference_path_ours


# ---- the default dataset ----------------------------------------------------------------------------

DEFAULT_DATASET = Path(__file__).resolve().parent.parent / "assets" / "episodes" / "default" / "default.json.gz"


def default_dataset_path() -> Path:
    """Where the shipped default dataset lives (built by ``t2e data build --preset default``)."""
    return DEFAULT_DATASET


def load_default_episodes() -> list[Episode]:
    if not DEFAULT_DATASET.exists():
        raise EpisodeFormatError(
            f"{DEFAULT_DATASET}: the default dataset is missing; rebuild it with "
            f"talk2escape.sim.worlds.dataset.default_dataset(regenerate=True)"
        )
    return load_episodes(DEFAULT_DATASET)


def find_episode(episodes: Sequence[Episode], episode_id: int | str) -> Episode:
    for e in episodes:
        if str(e.episode_id) == str(episode_id):
            return e
    known = ", ".join(str(e.episode_id) for e in episodes[:20])
    raise KeyError(f"episode {episode_id!r} not found (first ids: {known})")
