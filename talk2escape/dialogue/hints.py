"""Hint sources: who answers the robot's question when the monitor fires.

One protocol, :class:`HintSource`, with two implementations:

* :class:`OracleHintSource` -- the paper's guide: a sentence computed from a pose and the goal (and,
  for the geodesic variant, the shortest path). In simulation the runner's wiring hands it the ground
  truth pose; in the field, with a goal measured on site, it can be handed the estimate.
* :class:`HumanHintSource` -- a person at a terminal, over :class:`~talk2escape.dialogue.human.HumanChannel`,
  or at the web console, over :class:`~talk2escape.dialogue.supervisor.SupervisorDesk` (same calls).

Neither knows about simulators or worlds: what they see comes in as plain callables and arrays.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, Sequence, runtime_checkable

import numpy as np

from talk2escape.dialogue.human import HumanChannel

PoseFn = Callable[[], np.ndarray]  # () -> (x, y, yaw) in the frame the goal is given in
ShortestPath = Callable[[np.ndarray, np.ndarray], "np.ndarray | None"]  # (from_xy, goal_xy) -> xy polyline


@runtime_checkable
class HintSource(Protocol):
    """``hint(question, views, decision, step) -> (hint text or None, source name, latency_s)``.

    ``latency_s`` is the wall time the answer took (a person's thinking time; 0 for the oracle). In
    simulation the loop pays it in simulated time, standing, after the answer; on a real robot the
    loop keeps ticking while the source works, so it has been paid already.
    """

    def hint(self, question: str, views: Sequence[Any], decision: Any, step: int
             ) -> tuple[str | None, str, float]: ...


class OracleHintSource:
    """The oracle's hint for the robot at ``pose()`` and the goal ``goal`` (same frame)."""

    name = "oracle"

    def __init__(self, oracle: Callable[..., str], pose: PoseFn, goal: Sequence[float],
                 shortest_path: ShortestPath | None = None):
        self.oracle = oracle  # talk2escape.dialogue.oracle.make_oracle(cfg)
        self.pose = pose
        self.goal = np.asarray(goal, float)[:2]
        self.shortest_path = shortest_path  # only the geodesic oracle uses one

    def hint(self, question: str, views: Sequence[Any], decision: Any, step: int) -> tuple[str | None, str, float]:
        p = np.asarray(self.pose(), float)
        path = self.shortest_path(p[:2], self.goal) if self.shortest_path is not None else None
        return self.oracle(p[:2], float(p[2]), self.goal, path), self.name, 0.0


class HumanHintSource:
    """A person answers at the terminal; the four view images are named by their paths."""

    name = "human"

    def __init__(self, channel: HumanChannel, timeout_s: float | None = None,
                 view_paths: Callable[[int], list[str]] | None = None):
        self.channel = channel
        self.timeout_s = timeout_s  # None: the channel's own
        self.view_paths = view_paths  # step -> image paths (the recorder's view_paths)

    def hint(self, question: str, views: Sequence[Any], decision: Any, step: int) -> tuple[str | None, str, float]:
        paths = self.view_paths(step) if self.view_paths is not None else None
        ans = self.channel.ask(question, image_paths=paths, timeout_s=self.timeout_s)
        return ans.text, self.name, ans.latency_s

    def poll_intervene(self, step: int) -> tuple:
        """The human trigger's per-step poll, on the same channel (lines read ahead are kept)."""
        return self.channel.poll_intervene(step)

    def details(self) -> dict | None:
        """What the last answer carried beyond its text (a console: which past steps were looked at)."""
        details = getattr(self.channel, "details", None)
        return details() if details is not None else None
