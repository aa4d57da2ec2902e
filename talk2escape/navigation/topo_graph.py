"""A topological graph of the places the robot has been and the frontiers it could go to next.

Two kinds of node, in the odometry frame:

* *visited*: where the robot stood at a reasoning step (:meth:`TopologicalGraph.add_visit`). A visit
  within ``merge_radius`` of a visited node is that node again: its visit count goes up, and when the
  robot had left it in between, the step is flagged as a loop (the agent is shown that it is back
  somewhere it has been: the cue that it is going round in circles).
* *candidate*: a reachable frontier of the volumetric map
  (:meth:`~talk2escape.perception.volumetric_map.VolumetricMap.frontiers`), a way into unseen space
  (:meth:`TopologicalGraph.update_candidates`). Candidates within ``merge_radius`` of each other or
  of a visited node merge; a candidate follows its frontier as the frontier recedes (keeping its id),
  is dropped once its frontier is gone (the space behind it has been seen) or the map finds it
  unreachable, and becomes a visited node (same id) when the robot gets there.

Ids count up over both kinds and are never reused, so the agent's "go to node 7" means one place for
the whole episode. Edges join consecutive visited nodes and each candidate to the visited node it was
seen from. Conventions follow the MapGPT-style map of :mod:`talk2escape.navigation.waypoints` (merge
by distance, visit counts, sorted edges); the prompt data adds kinds, distances and bearings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import cv2
import numpy as np

from talk2escape.navigation.geodesic import GeodesicMap, OccupancyGrid
from talk2escape.perception.volumetric_map import Frontier, TopDownImage, VolumetricMap

VISITED = "visited"
CANDIDATE = "candidate"

_RGB_EDGE = (90, 90, 90)
_RGB_VISITED = (40, 160, 60)
_RGB_REVISITED = (230, 120, 30)  # visited more than once
_RGB_CANDIDATE = (30, 110, 230)
_RGB_UNREACHABLE = (170, 170, 170)
_RGB_CURRENT = (220, 30, 30)


@dataclass(frozen=True)
class TopoGraphConfig:
    merge_radius: float = 0.8  # m; places and frontiers closer than this are one node
    max_candidates: int = 12  # the largest frontiers are kept, so the prompt stays short
    min_frontier_cells: int = 0  # frontiers smaller than this (map cells) make no candidate (0: the map's own cut)


@dataclass
class TopoNode:
    id: int
    xy: np.ndarray  # (2,) odometry frame
    kind: str  # VISITED or CANDIDATE
    visits: int = 0  # reasoning steps spent here (visited nodes)
    first_step: int = 0
    last_step: int = 0
    frontier_cells: int = 0  # the frontier's size in map cells (candidates)
    parent: int | None = None  # candidates: the visited node it was seen from


class TopologicalGraph:
    """Visited places and candidate frontiers; see the module docstring for the rules."""

    def __init__(self, cfg: TopoGraphConfig = TopoGraphConfig()):
        self.cfg = cfg
        self.nodes: dict[int, TopoNode] = {}
        self.edges: set[tuple[int, int]] = set()  # (smaller id, larger id)
        self.current: int | None = None  # the visited node the robot is at
        self.robot_xy: np.ndarray | None = None  # where the robot was at the last visit
        self.step = 0  # visits so far
        self.loop_detected = False  # the last visit came back to a node the robot had left
        self.loops: list[tuple[int, int]] = []  # (step, node) of every loop
        self._next_id = 0

    # ---- queries ---------------------------------------------------------------------------------------
    def visited(self) -> list[TopoNode]:
        return [n for n in self.nodes.values() if n.kind == VISITED]

    def candidates(self) -> list[TopoNode]:
        return [n for n in self.nodes.values() if n.kind == CANDIDATE]

    def _nearest(self, xy: np.ndarray, kind: str) -> tuple[TopoNode | None, float]:
        best, best_d = None, math.inf
        for n in self.nodes.values():
            if n.kind == kind:
                d = float(np.linalg.norm(n.xy - xy))
                if d < best_d:
                    best, best_d = n, d
        return best, best_d

    def _new_node(self, xy: np.ndarray, kind: str, **kw: Any) -> TopoNode:
        node = TopoNode(id=self._next_id, xy=np.array(xy, float), kind=kind, first_step=self.step,
                        last_step=self.step, **kw)
        self.nodes[node.id] = node
        self._next_id += 1
        return node

    def _link(self, a: int, b: int) -> None:
        if a != b:
            self.edges.add((min(a, b), max(a, b)))

    def _drop(self, node_id: int) -> None:
        del self.nodes[node_id]
        self.edges = {e for e in self.edges if node_id not in e}

    # ---- updates ---------------------------------------------------------------------------------------
    def add_visit(self, xy: Sequence[float]) -> int:
        """The robot is at ``xy`` for this reasoning step; returns its (visited) node's id."""
        xy = np.asarray(xy, float)[:2]
        self.step += 1
        r = self.cfg.merge_radius
        node, d = self._nearest(xy, VISITED)
        if node is not None and d < r:
            # back at a known place: a loop when the robot had gone somewhere else in between
            self.loop_detected = self.current is not None and self.current != node.id
        else:
            self.loop_detected = False
            cand, dc = self._nearest(xy, CANDIDATE)
            if cand is not None and dc < r:  # arrived at a frontier: it becomes a place, same id
                node = cand
                node.kind, node.xy, node.frontier_cells, node.parent = VISITED, xy.copy(), 0, None
                self.edges = {e for e in self.edges if node.id not in e}
            else:
                node = self._new_node(xy, VISITED)
        node.visits += 1
        node.last_step = self.step
        # the frontiers the robot is standing on are explored
        for c in self.candidates():
            if np.linalg.norm(c.xy - xy) < r:
                self._drop(c.id)
        if self.current is not None and self.current in self.nodes:
            self._link(self.current, node.id)
        if self.loop_detected:
            self.loops.append((self.step, node.id))
        self.current = node.id
        self.robot_xy = xy.copy()
        return node.id

    def update_candidates(self, frontier_xys: Sequence[Frontier] | Sequence[Sequence[float]] | np.ndarray,
                          map: VolumetricMap, sizes: Sequence[int] | None = None) -> list[int]:
        """Refresh the candidates from this step's frontiers (:class:`Frontier` objects, whose
        ``anchor_xy`` and ``cells`` are used, or plain (x, y) points with optional ``sizes``).
        Returns the candidate ids now in the graph, largest frontier first."""
        pts, cells = _frontier_points(frontier_xys, sizes)
        r = self.cfg.merge_radius
        order = np.argsort(-cells, kind="stable")
        pts, cells = pts[order], cells[order]
        keep = cells >= self.cfg.min_frontier_cells
        pts, cells = pts[keep], cells[keep]
        visited = np.array([n.xy for n in self.visited()]).reshape(-1, 2)
        # frontiers at a visited place are explored; frontiers within the radius of a larger one merge into it
        chosen: list[int] = []
        for i, p in enumerate(pts):
            if len(visited) and np.min(np.linalg.norm(visited - p, axis=1)) < r:
                continue
            if any(np.linalg.norm(pts[j] - p) < r for j in chosen):
                continue
            chosen.append(i)
        pts, cells = pts[chosen], cells[chosen]
        # each existing candidate follows its nearest frontier (within the radius); one frontier per candidate
        old = self.candidates()
        taken: set[int] = set()
        pairs = sorted(((float(np.linalg.norm(c.xy - p)), c.id, i) for c in old for i, p in enumerate(pts)))
        matched: dict[int, int] = {}
        for d, cid, i in pairs:
            if d >= r or cid in matched or i in taken:
                continue
            matched[cid] = i
            taken.add(i)
        for c in old:
            if c.id not in matched:  # its frontier is gone: the space behind it has been seen
                self._drop(c.id)
                continue
            i = matched[c.id]
            c.xy, c.frontier_cells, c.last_step = pts[i].copy(), int(cells[i]), self.step
        for i, p in enumerate(pts):
            if i not in taken:
                self._new_node(p, CANDIDATE, frontier_cells=int(cells[i]), parent=self.current)
        # only what the robot can walk to from here stays a candidate
        start = self.robot_xy
        for c in self.candidates():
            if start is None or not map.reachable(start, c.xy):
                self._drop(c.id)
                continue
            if self.current is not None and self._closer_than_parent(c):
                if c.parent is not None:  # seen from here now, and nearer: it hangs on this node instead
                    self.edges.discard((min(c.id, c.parent), max(c.id, c.parent)))
                c.parent = self.current
            if c.parent is not None:
                self._link(c.id, c.parent)
        ranked = sorted(self.candidates(), key=lambda c: (-c.frontier_cells, c.id))
        for c in ranked[self.cfg.max_candidates:]:
            self._drop(c.id)
        return [c.id for c in ranked[:self.cfg.max_candidates]]

    def _closer_than_parent(self, c: TopoNode) -> bool:
        parent = self.nodes.get(c.parent) if c.parent is not None else None
        if parent is None:
            return True
        here = self.nodes[self.current].xy
        return c.parent != self.current and np.linalg.norm(here - c.xy) < np.linalg.norm(parent.xy - c.xy)

    # ---- for the agent ---------------------------------------------------------------------------------
    def as_prompt_data(self, map: VolumetricMap | None = None, heading_rad: float | None = None) -> dict:
        """JSON-able graph for a prompt: nodes (id, kind, xy, visits, distance and bearing from the robot at
        the current node; with a ``map``, the walking distance ``path_m`` too, None where unreachable),
        edges, the current node, the revisited nodes and whether this step closed a loop.

        ``bearing_deg`` is counter-clockwise from the odometry +x axis; with ``heading_rad`` (the robot's
        heading) ``relative_bearing_deg`` is from the robot's front, left positive, in (-180, 180]."""
        here = self.robot_xy
        paths = _path_lengths(map, here, self.nodes) if map is not None and here is not None else None
        out_nodes = []
        for n in sorted(self.nodes.values(), key=lambda n: n.id):
            item: dict[str, Any] = {"id": n.id, "kind": n.kind, "xy": [round(float(n.xy[0]), 2), round(float(n.xy[1]), 2)],
                                    "visits": n.visits, "current": n.id == self.current}
            if n.kind == CANDIDATE:
                item["frontier_cells"] = n.frontier_cells
            if here is not None:
                delta = n.xy - here
                item["distance_m"] = round(float(np.linalg.norm(delta)), 2)
                bearing = math.degrees(math.atan2(delta[1], delta[0])) if item["distance_m"] > 0 else 0.0
                item["bearing_deg"] = round(bearing, 1)
                if heading_rad is not None:
                    rel = math.remainder(bearing - math.degrees(heading_rad), 360.0)
                    item["relative_bearing_deg"] = round(180.0 if rel <= -180.0 else rel, 1)
            if paths is not None:
                length = paths[n.id]
                item["path_m"] = round(length, 2) if math.isfinite(length) else None
            out_nodes.append(item)
        return {"current": self.current, "step": self.step, "loop": self.loop_detected,
                "revisited": [n.id for n in self.visited() if n.visits > 1],
                "nodes": out_nodes, "edges": [list(e) for e in sorted(self.edges)]}

    def draw(self, image: TopDownImage, map: VolumetricMap | None = None) -> np.ndarray:
        """Draw edges, nodes and their ids on the map's top-down image (in place; returns ``image.rgb``).
        Visited nodes are filled (orange once revisited), candidates hollow (grey when ``map`` finds
        them unreachable now), the current node ringed in red."""
        img = image.rgb
        px = {nid: tuple(int(v) for v in np.round(image.pixel_of(n.xy))) for nid, n in self.nodes.items()}
        radius = max(3, int(round(0.12 * image.pixels_per_m)))
        for a, b in sorted(self.edges):
            if a in px and b in px:
                dashed = CANDIDATE in (self.nodes[a].kind, self.nodes[b].kind)
                _line(img, px[a], px[b], _RGB_EDGE, dashed)
        for nid, n in sorted(self.nodes.items()):
            p = px[nid]
            if n.kind == VISITED:
                cv2.circle(img, p, radius, _RGB_REVISITED if n.visits > 1 else _RGB_VISITED, -1, cv2.LINE_AA)
            else:
                ok = map is None or self.robot_xy is None or map.reachable(self.robot_xy, n.xy)
                cv2.circle(img, p, radius, _RGB_CANDIDATE if ok else _RGB_UNREACHABLE, 2, cv2.LINE_AA)
            if nid == self.current:
                cv2.circle(img, p, radius + 3, _RGB_CURRENT, 2, cv2.LINE_AA)
            org = (p[0] + radius + 2, p[1] - radius - 2)
            cv2.putText(img, str(nid), org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 3, cv2.LINE_AA)
            cv2.putText(img, str(nid), org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        return img


def _frontier_points(frontiers, sizes) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) points and (N,) sizes from Frontier objects or plain points."""
    items = list(frontiers)
    if items and isinstance(items[0], Frontier):
        pts = np.array([f.anchor_xy for f in items], float).reshape(-1, 2)
        cells = np.array([f.cells for f in items], int)
    else:
        pts = np.asarray(items, float).reshape(-1, 2)
        cells = np.asarray(sizes, int) if sizes is not None else np.ones(len(pts), int)
    if len(cells) != len(pts):
        raise ValueError(f"{len(pts)} frontier points but {len(cells)} sizes")
    return pts, cells


def _path_lengths(map: VolumetricMap, start: np.ndarray, nodes: dict[int, TopoNode]) -> dict[int, float]:
    """Walking distance (8-connected grid path over the map's traversable cells) from ``start`` to each
    node; inf where the map finds no path."""
    trav = map.traversable()
    if not trav.any():
        return {nid: math.inf for nid in nodes}
    dist = GeodesicMap(OccupancyGrid(~trav, map.origin, map.cell_size)).field(start)
    snap = int(math.ceil(map.cfg.goal_snap / map.cell_size))
    out = {}
    for nid, n in nodes.items():
        if not map.reachable(start, n.xy):
            out[nid] = math.inf
            continue
        r, c = (int(v) for v in map.xy_to_cell(n.xy))
        patch = dist[max(0, r - snap):r + snap + 1, max(0, c - snap):c + snap + 1]
        out[nid] = float(patch.min()) if patch.size else math.inf
    return out


def _line(img: np.ndarray, a: tuple[int, int], b: tuple[int, int], rgb: tuple[int, int, int], dashed: bool) -> None:
    if not dashed:
        cv2.line(img, a, b, rgb, 2, cv2.LINE_AA)
        return
    n = max(1, int(np.hypot(b[0] - a[0], b[1] - a[1]) // 8))
    for k in range(0, n, 2):
        p = (int(a[0] + (b[0] - a[0]) * k / n), int(a[1] + (b[1] - a[1]) * k / n))
        q = (int(a[0] + (b[0] - a[0]) * (k + 1) / n), int(a[1] + (b[1] - a[1]) * (k + 1) / n))
        cv2.line(img, p, q, rgb, 1, cv2.LINE_AA)
