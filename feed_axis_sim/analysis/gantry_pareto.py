"""The Pareto front between the Table 2 error and the coupling error of searched gantry parameter sets."""
from __future__ import annotations

import math
from typing import Any, Sequence

__all__ = ["pareto_front"]



def pareto_front(points: Sequence[dict[str, Any]], a: str = "table2_pct", b: str = "coupling_violation"
                 ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The non-dominated points of ``points`` (both keys minimised), sorted by ``a``, and the knee:
    the front point farthest from the line between its two ends, each axis scaled to the ends' span."""
    front = [p for p in points if not any(q[a] <= p[a] and q[b] <= p[b] and (q[a] < p[a] or q[b] < p[b])
                                          for q in points)]
    front.sort(key=lambda p: p[a])
    if len(front) < 3:
        return front, front[0]
    (a0, b0), (a1, b1) = (front[0][a], front[0][b]), (front[-1][a], front[-1][b])
    sa, sb = max(a1 - a0, 1e-12), max(b0 - b1, 1e-12)

    def dist(p: dict[str, Any]) -> float:
        x, y = float(p[a] - a0) / sa, float(p[b] - b1) / sb        # ends at (0, 1) and (1, 0)
        return float((1.0 - x - y) / math.sqrt(2.0))
    return front, max(front[1:-1], key=dist)
