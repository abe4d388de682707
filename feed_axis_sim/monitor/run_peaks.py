"""The run's peaks as the nodes see them, for a run that is not recorded.

A recorded run's summary comes from ``analyze``'s streamed pass over the bag; without a bag
the monitor keeps these from the (setpoint, state) pairs it joins anyway, on the same
definitions: following error = setpoint position - position feedback per axis (the stepper:
the ideal pulse position), peak of its magnitude [m].
"""
from __future__ import annotations

from typing import Any

import numpy as np

from feed_axis_sim.typing import FloatArray

__all__ = ["FollowingErrorPeak"]


class FollowingErrorPeak:
    """Running peak of |x_set - x_fb| per axis [m] over the pairs fed.

    A non-finite error (a NaN setpoint or feedback) makes its axis's peak NaN for the rest
    of the run: the summary then shows that the run had no valid peak rather than hiding it.
    """

    def __init__(self) -> None:
        self.peak: FloatArray | None = None

    def feed(self, sp: Any, st: Any) -> None:
        """One (setpoint, state) pair: ``sp.position`` (n,) [m] or, the stepper's,
        ``sp.ideal_position`` [m]; ``st.axis_position`` (m,) [m]. The first min(n, m) axes count."""
        pos = np.asarray(sp.position if hasattr(sp, "position") else (sp.ideal_position,), dtype=float)
        n = min(pos.size, st.axis_position.size)
        e = np.abs(pos[:n] - st.axis_position[:n])
        self.peak = e if self.peak is None else np.maximum(self.peak, e)

    def result(self) -> list[float]:
        """The peak per axis [m]; empty before the first pair."""
        return [] if self.peak is None else self.peak.tolist()
