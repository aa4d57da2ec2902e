"""Oracle hints: the ground-truth guide's answer to the robot's question.

Conventions (the whole stack's): z up, x/y on the floor, yaw counter-clockwise, SI units, so
``heading`` is the robot's yaw in **radians** and a positive relative angle is to the robot's left.

Euclidean hint (the paper's formula)::

    d     = ||p_g - p_t||_xy
    theta = atan2(p_g.y - p_t.y, p_g.x - p_t.x) - heading, wrapped to (-180 deg, 180 deg]
    h_t   = "You are very close to the goal."                          if d < d_th
            "The goal is on your {dir}, turn {dir} about {A}°. Distance to goal: {D} m."  otherwise

with dir = "left" iff theta > 0, A = |theta| rounded half-up to whole degrees, D = d rounded
half-up to 0.1 m and written with one decimal.

Edge cases, decided here: theta = 180 deg exactly (goal straight behind) is inside the interval and
positive, so it is "left ... about 180°". theta = 0 exactly (goal straight ahead) is not > 0, so it
is "right ... about 0°" -- the literal rule, with an angle of 0 that tells any reader to go straight.

Geodesic hint: the shortest path (computed by the caller from the ground-truth map) told as a guide who
knows the building tells it: the way's first straight stretch (its leg: as far along the path as it stays
within ``LEG_TOLERANCE_M`` of the straight line, at least ``lookahead`` metres), then how far the goal is
along the way::

    h_t = "The way to the goal is on your {dir}: turn {dir} about {A}° and go about {L} m.
           Distance to goal along the way: {D} m."

with A the bearing of the leg's end, L its length and D the path length (both like D above). Where the
leg reaches the goal (the goal in a straight line from here) it is the Euclidean sentence, with the path
length. Either way the hint never points through a wall, and a reader who walks the leg is on the way:
a goal place dead-reckoned from a bearing and the path length would lie beyond a wall.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

VERY_CLOSE = "You are very close to the goal."
LEG_TOLERANCE_M = 0.15  # m a straight stretch may bend away from its chord and still be one leg
LEG_SAMPLE_M = 0.1  # m between the points a leg is checked at


def wrap_deg(angle: float) -> float:
    """Wrap an angle in degrees to (-180, 180]."""
    a = (float(angle) + 180.0) % 360.0 - 180.0  # [-180, 180)
    return 180.0 if a <= -180.0 else a


def _round_half_up(x: float, ndigits: int = 0) -> float:
    scale = 10.0**ndigits
    # the small epsilon absorbs binary representation error (2.25 -> 2.2499999... stays 2.3)
    return math.floor(x * scale + 0.5 + 1e-9) / scale


def _xy(p: Sequence[float]) -> np.ndarray:
    a = np.asarray(p, dtype=float).ravel()
    if a.size < 2:
        raise ValueError(f"a position needs x and y, got {p!r}")
    return a[:2]


def relative_bearing_deg(position: Sequence[float], heading: float, target: Sequence[float]) -> float:
    """theta: the bearing of ``target`` seen from ``position`` relative to ``heading`` (rad), in
    degrees wrapped to (-180, 180]; positive is to the left."""
    delta = _xy(target) - _xy(position)
    phi = math.degrees(math.atan2(delta[1], delta[0]))
    return wrap_deg(phi - math.degrees(heading))


def format_hint(theta_deg: float, distance: float) -> str:
    """The oracle sentence for a relative angle (deg, (-180, 180]) and a distance (m)."""
    direction = "left" if theta_deg > 0 else "right"
    a = int(_round_half_up(abs(theta_deg)))
    d = _round_half_up(distance, 1)
    return f"The goal is on your {direction}, turn {direction} about {a}°. Distance to goal: {d:.1f} m."


def oracle_hint(position: Sequence[float], heading: float, goal: Sequence[float], d_th: float = 1.0) -> str:
    """The paper's oracle hint from ground truth (straight line to the goal).

    ``position`` and ``goal`` are (x, y) or (x, y, z) in the world frame (only x, y are used);
    ``heading`` is the robot's yaw in radians (CCW from +x).
    """
    d = float(np.linalg.norm(_xy(goal) - _xy(position)))
    if d < d_th:
        return VERY_CLOSE
    return format_hint(relative_bearing_deg(position, heading, goal), d)


def _polyline(position: Sequence[float], path: Sequence[Sequence[float]], goal: Sequence[float]) -> np.ndarray:
    pts = [_xy(position)] + [_xy(p) for p in path] + [_xy(goal)]
    out = [pts[0]]
    for p in pts[1:]:
        if np.linalg.norm(p - out[-1]) > 1e-9:
            out.append(p)
    return np.array(out)


def path_length(points: Sequence[Sequence[float]]) -> float:
    """Length of an xy polyline (m)."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1).sum())


def point_along(points: Sequence[Sequence[float]], s: float) -> np.ndarray:
    """The xy point at arc length ``s`` along a polyline (clamped to its ends)."""
    pts = np.asarray(points, dtype=float)[:, :2]
    if len(pts) == 1 or s <= 0:
        return pts[0].copy()
    for a, b in zip(pts[:-1], pts[1:]):
        seg = float(np.linalg.norm(b - a))
        if s <= seg:
            return a + (b - a) * (s / seg) if seg > 0 else a.copy()
        s -= seg
    return pts[-1].copy()


def first_leg(points: Sequence[Sequence[float]], min_length: float = 1.0,
              tolerance: float = LEG_TOLERANCE_M) -> float:
    """Arc length of a polyline's first straight stretch: the longest ``s`` for which every point of the
    polyline up to ``s`` lies within ``tolerance`` of the chord from its start to the point at ``s`` (at
    least ``min_length``, at most the whole length)."""
    pts = np.asarray(points, dtype=float)[:, :2]
    length = path_length(pts)
    if length <= min_length:
        return length
    ts = np.append(np.arange(0.0, length, LEG_SAMPLE_M), length)
    samples = np.array([point_along(pts, t) for t in ts])
    leg = min_length
    for j in range(1, len(ts)):
        chord = samples[j] - samples[0]
        n = float(np.linalg.norm(chord))
        if n < 1e-9:
            continue
        rel = samples[: j + 1] - samples[0]
        off = np.abs(rel[:, 0] * chord[1] - rel[:, 1] * chord[0]) / n
        if off.max() > tolerance:
            break
        leg = max(leg, float(ts[j]))
    return leg


def format_route_hint(theta_deg: float, leg: float, distance: float) -> str:
    """The geodesic oracle's sentence: the first leg's bearing (deg) and length (m), the path length (m)."""
    direction = "left" if theta_deg > 0 else "right"
    a = int(_round_half_up(abs(theta_deg)))
    return (f"The way to the goal is on your {direction}: turn {direction} about {a}° and go about "
            f"{_round_half_up(leg, 1):.1f} m. Distance to goal along the way: {_round_half_up(distance, 1):.1f} m.")


def geodesic_oracle_hint(
    position: Sequence[float],
    heading: float,
    path: Sequence[Sequence[float]],
    goal: Sequence[float],
    d_th: float = 1.0,
    lookahead: float = 1.0,
) -> str:
    """Like :func:`oracle_hint`, but along the shortest path instead of straight through walls.

    ``path`` is the shortest path as xy points from (about) the robot to (about) the goal, computed
    by the caller from the ground-truth map. The polyline used is robot -> path... -> goal (points that
    coincide are merged), so a path that omits its end points still works. The hint tells its first leg
    (:func:`first_leg`, at least ``lookahead`` m) and the polyline's length; a leg that reaches the goal
    makes the Euclidean sentence with that length. "Very close" means a path length below ``d_th``. An
    empty path degrades to the straight line, i.e. :func:`oracle_hint`.
    """
    if lookahead <= 0:
        raise ValueError("lookahead must be > 0")
    line = _polyline(position, path, goal)
    length = path_length(line)
    if length < d_th:
        return VERY_CLOSE
    leg = first_leg(line, min(lookahead, length))
    theta = relative_bearing_deg(position, heading, point_along(line, leg))
    if leg >= length - 1e-6:
        return format_hint(theta, length)
    return format_route_hint(theta, leg, length)


def make_oracle(cfg=None):
    """A callable ``hint(position, heading, goal, path=None) -> str`` for the configured oracle.

    ``cfg`` is a DialogueConfig or a RunConfig (its ``dialogue`` section) or None (defaults). The
    geodesic oracle needs ``path``; without one it falls back to the straight line.
    """
    if cfg is None:
        from talk2escape.config import DialogueConfig

        cfg = DialogueConfig()
    cfg = getattr(cfg, "dialogue", cfg)
    d_th, kind, lookahead = cfg.d_th, cfg.oracle, cfg.geodesic_lookahead

    def hint(position, heading, goal, path=None) -> str:
        if kind == "geodesic" and path is not None:
            return geodesic_oracle_hint(position, heading, path, goal, d_th=d_th, lookahead=lookahead)
        return oracle_hint(position, heading, goal, d_th=d_th)

    hint.kind = kind  # type: ignore[attr-defined]
    return hint
