"""The run's peaks as the nodes see them, for a run that is not recorded.

A recorded run's summary comes from ``analyze``'s streamed pass over the bag; without a bag
the monitor keeps these from the (setpoint, state) pairs it joins anyway, on the same
definitions: following error = setpoint position - position feedback per axis (the stepper:
the ideal pulse position), peak of its magnitude [m].
"""
from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["FollowingErrorPeak"]


class FollowingErrorPeak:
    """Running peak of |x_set - x_fb| per axis [m] over the pairs fed."""

    def __init__(self) -> None:
        self.peak: np.ndarray | None = None

    def feed(self, sp: Any, st: Any) -> None:
        pos = np.asarray(sp.position if hasattr(sp, "position") else (sp.ideal_position,), dtype=float)
        n = min(pos.size, st.axis_position.size)
        e = np.abs(pos[:n] - st.axis_position[:n])
        self.peak = e if self.peak is None else np.maximum(self.peak, e)

    def result(self) -> list[float]:
        return [] if self.peak is None else self.peak.tolist()
