"""The speed profile of seed paper 002, Section 5: velocity built from third-order polynomial steps.

The paper commands each axis with a velocity that rises and falls in cubic steps (the
ADAMS-style ``STEP(t, t0, 0, t1, v)`` = v (3τ² - 2τ³), τ = (t - t0)/(t1 - t0))::

    0.5-0.6 s accelerate to +v,   0.6-0.9 s cruise,   0.9-1.0 s decelerate to 0
    1.5-1.6 s accelerate to -v,   1.6-1.9 s cruise,   1.9-2.0 s decelerate to 0

with v = 18 m/min; the mean acceleration over a 0.1 s step is v/0.1 s = 3 m/s² ≈ 0.3 g
(peak 1.5 v/0.1 s = 4.5 m/s²). The position is the exact integral, so the move returns to
its start. This differs from :class:`feed_axis_sim.control.profiles.CubicStep` (a cubic
*position* step), hence this module.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from feed_axis_sim.typing import FloatArray

__all__ = ["PaperSpeedProfile"]


@dataclass(frozen=True)
class PaperSpeedProfile:
    """One axis of the paper's motion, ``sample(t) -> (pos, vel, acc)`` relative to ``start``.

    Parameters
    ----------
    v : float
        Cruise speed [m/s] (18 m/min = 0.3 m/s); the sign gives the first direction.
    start : float
        Start position [m].
    steps : tuple of (t0, t1, dv)
        The velocity steps [s, s, m/s]; ``dv`` in units of ``v``.
    """

    v: float = 0.3
    start: float = 0.0
    steps: tuple[tuple[float, float, float], ...] = (
        (0.5, 0.6, 1.0), (0.9, 1.0, -1.0), (1.5, 1.6, -1.0), (1.9, 2.0, 1.0))

    def sample(self, t: float) -> tuple[float, float, float]:
        """Position [m], velocity [m/s] and acceleration [m/s²] at time t [s]."""
        x, v, a = self.start, 0.0, 0.0
        for t0, t1, dv in self.steps:
            T = t1 - t0
            V = dv * self.v
            if t <= t0:
                continue
            if t >= t1:
                v += V
                x += V * (t - t1) + V * T / 2.0      # ∫ of the full step
                continue
            s = (t - t0) / T
            v += V * (3 * s**2 - 2 * s**3)
            a += V * (6 * s - 6 * s**2) / T
            x += V * T * (s**3 - 0.5 * s**4)
        return x, v, a

    def sample_array(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Vectorised :meth:`sample` over t (n,)."""
        out = np.array([self.sample(float(ti)) for ti in np.atleast_1d(t)])
        return out[:, 0], out[:, 1], out[:, 2]

    @property
    def stroke(self) -> float:
        """Travel of the first leg [m]: v (0.05 + 0.3 + 0.05) s = 0.12 m at 18 m/min."""
        return float(self.sample(1.2)[0] - self.start)
