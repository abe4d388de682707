"""Stribeck friction with a smooth regularisation through zero speed, for any model.

The curve is eq. (5) of seed paper 001 (Stribeck with exponent δ) made odd and
regularised, plus an optional viscous part::

    F(v) = [F_c + (F_s - F_c) exp(-(|v| / v_s)^δ)] · tanh(v / v_eps) + b_v · v

* ``F_c``   Coulomb (running) level, ``F_s`` static (breakaway) level, ``F_s >= F_c``
  is usual but not required (``F_s < F_c`` gives a curve rising with speed).
* ``v_s``   Stribeck speed (where the static hump has decayed to 1/e), ``δ`` its exponent
  (δ = 2 is the common empirical value, "Gaussian" Stribeck).
* ``v_eps`` regularisation speed: the sign function is replaced by tanh(v / v_eps), so
  the force is continuous and differentiable through v = 0 (no chatter, usable with any
  ODE solver). The price is creep: under a load F < F_s the body slides at about
  ``v_eps · artanh(F / F_s)``. Choose ``v_eps`` well below the speeds of interest and
  mind that the slope at zero, ``F_s / v_eps``, is an (explicit-integrator) stiffness.
* ``b_v``   viscous coefficient.

The same function serves translation (N, m/s) and rotation (N m, rad/s); the units of
the result are those of ``F_c``, ``F_s`` and ``b_v · v``. It returns the *resisting*
magnitude with the sign of ``v``: the equation of motion subtracts it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Union, overload

import numpy as np

from feed_axis_sim.params import build, spec

__all__ = ["stribeck", "stribeck_slope", "StribeckParams"]

ArrayLike = Union[float, np.ndarray]


@overload
def stribeck(v: float, F_c: float, F_s: float, v_s: float, delta: float = ...,
             b_v: float = ..., v_eps: float = ...) -> float: ...
@overload
def stribeck(v: np.ndarray, F_c: float, F_s: float, v_s: float, delta: float = ...,
             b_v: float = ..., v_eps: float = ...) -> np.ndarray: ...


def stribeck(v: ArrayLike, F_c: float, F_s: float, v_s: float, delta: float = 2.0, b_v: float = 0.0,
             v_eps: float = 1e-6) -> ArrayLike:
    """Regularised Stribeck friction force (or torque) at the speed ``v``.

    Parameters
    ----------
    v : float or ndarray, any shape
        Sliding speed [m/s] or [rad/s].
    F_c, F_s : float
        Coulomb and static friction level [N] or [N m], >= 0.
    v_s : float
        Stribeck speed [m/s] or [rad/s], > 0.
    delta : float
        Stribeck exponent [-], > 0 (2 is the usual empirical value).
    b_v : float
        Viscous coefficient [N s/m] or [N m s/rad].
    v_eps : float
        Regularisation speed of the tanh sign [m/s] or [rad/s], > 0.

    Returns
    -------
    float or ndarray, shape of ``v``
        Friction force with the sign of ``v`` (the equation of motion subtracts it).
        A Python float in, a Python float out (fast path for per-step use).
    """
    if isinstance(v, (float, int)):
        a = abs(v) / v_s
        # δ = 2 is the common case: a*a is ~10x cheaper than a**2.0 with pow()
        hump = math.exp(-(a * a if delta == 2.0 else a ** delta))
        return (F_c + (F_s - F_c) * hump) * math.tanh(v / v_eps) + b_v * v
    w = np.asarray(v, dtype=float)
    humps = np.exp(-np.abs(w / v_s) ** delta)
    return (F_c + (F_s - F_c) * humps) * np.tanh(w / v_eps) + b_v * w


def stribeck_slope(v: ArrayLike, F_c: float, F_s: float, v_s: float, delta: float = 2.0, b_v: float = 0.0,
                   v_eps: float = 1e-6) -> ArrayLike:
    """dF/dv of :func:`stribeck` (for Jacobians and stability estimates), same shapes/units.

    At v = 0 the slope is ``F_s / v_eps + b_v``, the largest it gets.
    """
    v = np.asarray(v, dtype=float)
    a = np.abs(v / v_s)
    hump = np.exp(-a ** delta)
    level = F_c + (F_s - F_c) * hump
    # d|v|^δ/dv = δ |v|^(δ-1) sign(v) / v_s^δ ; written with a to stay finite at v = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        dlevel = np.where(a > 0, -(F_s - F_c) * hump * delta * a ** (delta - 1.0)
                          * np.sign(v) / v_s, 0.0)
    t = np.tanh(v / v_eps)
    out = dlevel * t + level * (1.0 - t * t) / v_eps + b_v
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True, kw_only=True)
class StribeckParams:
    """Generic Stribeck parameter group (translation or rotation; units follow the use).

    Build it from a parameter mapping with :meth:`from_mapping`; call it like a function.
    """

    F_c: float = spec(0.0, min=0.0, doc="Coulomb (running) friction level [N or N m]")
    F_s: float = spec(0.0, min=0.0, doc="static (breakaway) friction level [N or N m]")
    v_s: float = spec(1e-3, positive=True, doc="Stribeck speed [m/s or rad/s]")
    delta: float = spec(2.0, positive=True, doc="Stribeck exponent [-]")
    b_v: float = spec(0.0, min=0.0, doc="viscous coefficient [N s/m or N m s/rad]")
    v_eps: float = spec(1e-6, positive=True, doc="tanh regularisation speed [m/s or rad/s]")

    @classmethod
    def from_mapping(cls, mapping: dict[str, Any], prefix: str = "") -> "StribeckParams":
        """Build from a nested parameter mapping, validated; ``prefix`` names its keys in errors."""
        params: StribeckParams = build(cls, mapping, prefix)
        return params

    def __call__(self, v: ArrayLike) -> ArrayLike:
        return stribeck(v, self.F_c, self.F_s, self.v_s, self.delta, self.b_v, self.v_eps)
