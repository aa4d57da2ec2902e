"""VLN-CE navigation metrics (Krantz et al. 2020; nDTW/SDTW from Ilharco et al. 2019).

Definitions (success distance ``d_s = 3.0 m``):

* NE  -- navigation error: geodesic distance from the stop position to the goal.
* SR  -- success: the agent called stop and NE < d_s.
* OSR -- oracle success: some point of the trajectory is within d_s (geodesic) of the goal.
* TL  -- trajectory length PL: sum of the Euclidean steps of the trajectory.
* SPL -- SR * d0 / max(d0, PL), d0 = geodesic start-to-goal distance.
* nDTW -- exp(-DTW(P, R) / (|R| * d_s)), DTW with Euclidean point cost, computed exactly.
* SDTW -- SR * nDTW.
* Count -- dialogue interventions; Rate -- interventions / reasoning steps.

Everything here is pure: geodesic distances come in as a callable or as precomputed numbers, so the
module needs no world. Habitat's VLN-CE uses fastdtw (an approximation); we use the exact O(N M)
dynamic programme. Trajectories are resampled every 0.25 m by default before nDTW (VLN-CE's agent moves
0.25 m per forward step and its reference ``locations`` are spaced the same way), so nDTW does not
depend on how often a caller logged positions.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Callable, Iterable, Mapping, Sequence

import numpy as np

from talk2escape.navigation.geodesic import path_length, resample_path

if TYPE_CHECKING:
    from talk2escape.navigation.episodes import Episode

SUCCESS_DISTANCE = 3.0


def _as_points(p: np.ndarray | Sequence[Sequence[float]], name: str) -> np.ndarray:
    a = np.asarray(p, dtype=float)
    if a.ndim != 2 or a.shape[0] == 0:
        raise ValueError(f"{name}: expected a non-empty (N, D) array of points, got shape {a.shape}")
    return a


def dtw(path: np.ndarray | Sequence[Sequence[float]], reference: np.ndarray | Sequence[Sequence[float]]) -> float:
    """Exact dynamic time warping distance with Euclidean point cost (steps (1,0), (0,1), (1,1))."""
    p = _as_points(path, "path")
    r = _as_points(reference, "reference")
    if p.shape[1] != r.shape[1]:
        raise ValueError(f"path has {p.shape[1]}-D points, reference {r.shape[1]}-D")
    cost = np.linalg.norm(p[:, None, :] - r[None, :, :], axis=2)  # (N, M)
    n, m = cost.shape
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    # row by row; within a row the horizontal recursion is sequential, the rest is vectorised
    for i in range(1, n + 1):
        prev = acc[i - 1]
        best_vd = np.minimum(prev[1:], prev[:-1])  # from (i-1, j) or (i-1, j-1)
        row = acc[i]
        c = cost[i - 1]
        for j in range(1, m + 1):
            row[j] = c[j - 1] + min(best_vd[j - 1], row[j - 1])
    return float(acc[n, m])


def ndtw(path: np.ndarray | Sequence[Sequence[float]], reference: np.ndarray | Sequence[Sequence[float]],
         threshold: float = SUCCESS_DISTANCE) -> float:
    """Normalised DTW: exp(-DTW(path, reference) / (|reference| * threshold)), in (0, 1]."""
    r = _as_points(reference, "reference")
    return float(math.exp(-dtw(path, r) / (len(r) * threshold)))


def spl(success: bool | float, d0: float, path_length: float) -> float:
    """Success weighted by path length: S * d0 / max(d0, PL)."""
    if d0 < 0 or path_length < 0:
        raise ValueError(f"spl: distances must be >= 0 (d0={d0}, path_length={path_length})")
    if not success:
        return 0.0
    denom = max(d0, path_length)
    return 1.0 if denom == 0 else float(d0 / denom)


@dataclass(frozen=True)
class EpisodeMetrics:
    ne: float  # m
    sr: float  # 0 or 1
    osr: float  # 0 or 1
    spl: float
    tl: float  # m
    ndtw: float
    sdtw: float
    count: int  # dialogue interventions
    rate: float  # interventions / reasoning steps
    d0: float  # start-to-goal geodesic distance used for SPL
    stop_called: bool

    def as_dict(self) -> dict:
        return asdict(self)


GeodesicFn = Callable[[np.ndarray], float]  # world point (2,) or (3,) -> geodesic distance to the goal


def episode_metrics(
    trajectory: np.ndarray | Sequence[Sequence[float]],
    reference: np.ndarray | Sequence[Sequence[float]],
    goal: Sequence[float],
    distance_to_goal: GeodesicFn | Sequence[float],
    d0: float | None = None,
    stop_called: bool = True,
    interventions: int = 0,
    reasoning_steps: int = 0,
    success_distance: float = SUCCESS_DISTANCE,
    resample: float | None = 0.25,
) -> EpisodeMetrics:
    """All VLN-CE metrics of one episode.

    ``trajectory``: the agent's positions in order (N, 2|3), first = start, last = stop position.
    ``reference``: the reference path (R2R-CE ``reference_path`` or the gt ``locations``), same frame.
    ``distance_to_goal``: a callable giving the geodesic distance from a point to the goal, or the
    precomputed distances for every trajectory point. ``d0``: start-to-goal geodesic distance (by
    default, the distance of the first trajectory point). ``resample``: spacing in metres at which
    trajectory and reference are resampled before nDTW (``None`` keeps them as given).

    OSR only evaluates the geodesic at points whose straight-line distance to the goal is below the
    success distance: a geodesic distance is never shorter than the straight line, so other points
    cannot count.
    """
    traj = _as_points(trajectory, "trajectory")
    ref = _as_points(reference, "reference")
    dim = min(traj.shape[1], ref.shape[1], len(goal))
    traj, ref = traj[:, :dim], ref[:, :dim]
    g = np.asarray(goal, dtype=float)[:dim]

    if callable(distance_to_goal):
        fn = distance_to_goal
        ne = float(fn(traj[-1]))
        if d0 is None:
            d0 = float(fn(traj[0]))
        eucl = np.linalg.norm(traj - g, axis=1)
        osr = any(float(fn(p)) < success_distance for p in traj[eucl < success_distance])
    else:
        dists = np.asarray(distance_to_goal, dtype=float)
        if dists.shape != (len(traj),):
            raise ValueError(f"distance_to_goal: expected {len(traj)} distances, got shape {dists.shape}")
        ne = float(dists[-1])
        if d0 is None:
            d0 = float(dists[0])
        osr = bool(np.any(dists < success_distance))
    # a stop inside the radius is also an oracle success (keeps OSR >= SR whatever the callable does)
    sr = bool(stop_called and ne < success_distance)
    osr = bool(osr or ne < success_distance)
    tl = path_length(traj)
    if resample:
        p_dtw, r_dtw = resample_path(traj, resample), resample_path(ref, resample)
    else:
        p_dtw, r_dtw = traj, ref
    nd = ndtw(p_dtw, r_dtw, threshold=success_distance)
    if interventions < 0 or reasoning_steps < 0:
        raise ValueError("interventions and reasoning_steps must be >= 0")
    rate = interventions / reasoning_steps if reasoning_steps else 0.0
    return EpisodeMetrics(
        ne=ne, sr=float(sr), osr=float(osr), spl=spl(sr, d0, tl), tl=tl, ndtw=nd, sdtw=float(sr) * nd,
        count=int(interventions), rate=float(rate), d0=float(d0), stop_called=bool(stop_called),
    )


def aggregate(results: Iterable[EpisodeMetrics | Mapping[str, float]]) -> dict[str, float]:
    """Means over episodes (SR/OSR/SPL/nDTW/SDTW as fractions, NE/TL in metres, Count mean, Rate mean)."""
    rows = [r.as_dict() if isinstance(r, EpisodeMetrics) else dict(r) for r in results]
    if not rows:
        return {"episodes": 0}
    keys = ["ne", "sr", "osr", "spl", "tl", "ndtw", "sdtw", "count", "rate"]
    out: dict[str, float] = {"episodes": len(rows)}
    for k in keys:
        out[k] = float(np.mean([float(r[k]) for r in rows]))
    return out


def metrics_for_episode(
    episode: "Episode",
    trajectory: np.ndarray | Sequence[Sequence[float]],
    distance_to_goal: GeodesicFn | Sequence[float],
    gt: Mapping[str, Mapping] | None = None,
    stop_called: bool = True,
    interventions: int = 0,
    reasoning_steps: int = 0,
) -> EpisodeMetrics:
    """:func:`episode_metrics` for an R2R-CE episode: trajectory in our (MuJoCo) frame, floor points
    (N, 2) or (N, 3); reference = the gt ``locations`` if given, else ``reference_path``; d0 = the
    episode's ``info.geodesic_distance`` when present; success distance = the goal radius."""
    from talk2escape.navigation.episodes import reference_locations

    ref = reference_locations(episode, dict(gt) if gt is not None else None)[:, :2]
    traj = np.asarray(trajectory, dtype=float)[:, :2]
    return episode_metrics(
        traj, ref, episode.goal_ours[:2], distance_to_goal, d0=episode.geodesic_distance,
        stop_called=stop_called, interventions=interventions, reasoning_steps=reasoning_steps,
        success_distance=episode.success_radius,
    )
