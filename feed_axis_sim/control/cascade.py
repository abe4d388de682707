"""Cascade position/velocity controller of a CNC feed axis (seed paper 000, Section 3.1, Fig. 3).

Position loop: P with gain kv plus velocity feed-forward k_FF, output a velocity reference::

    v_ref = kv (x_ref - x_meas) + k_FF v_set            [m/s]
    ω_ref = v_ref / h                                   [rad/s] at the motor

Velocity loop: PI on the motor speed, output the armature voltage::

    e = ω_ref - ω1,   V_a = k_p e + k_i ∫ e dt,   |V_a| <= V_max

The amplifier's current limit i_max acts as a voltage window around the back-EMF,
k_e ω1 ± R i_max (the quasi-static current limit of a voltage-mode amplifier, exact for
an armature whose L/R is short against the control period).

kv is entered in 1/min as the CNC shows it (1000 1/min = 1 (m/min)/mm = 16.67 1/s) and
converted once here. Anti-windup by conditional integration: the integrator holds while the
output is saturated and the error drives it further into saturation. The controller is a
sampled-data system at the control period ``T`` (forward-Euler integrator).

The control law is one implementation over R rows (R axes, or R variants of one axis):
:func:`speed_reference` and :func:`velocity_loop` are pure functions of the parameters
(:class:`CascadeParams`, one column per row), the integrator state and the inputs, each an
array of shape (R,); compiled loops over the rows make R = 1 as cheap as scalar code. The
caller owns the integrator: :class:`CascadeController` for one axis (the nodes, the batch
schedule), the studies' R-row loop for many. The two loops are separate functions: where
the drive closes the velocity loop (``rates.drive_velocity_loop_hz``, cyclic synchronous
velocity), the NC runs the position loop and the drive the velocity loop at its own period.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numba
import numpy as np

from feed_axis_sim.params import KV_PER_MIN_TO_PER_S, build, spec
from feed_axis_sim.typing import BoolArray, FloatArray

__all__ = ["CascadeGains", "CascadeController", "CascadeParams", "ControlOutput", "cascade_update",
           "speed_reference", "velocity_loop", "omega_ref_row", "pi_row"]

@dataclass(frozen=True, kw_only=True)
class CascadeGains:
    """The ``controller.*`` section: position-loop kv and feed-forward, velocity-loop PI gains, voltage limit."""

    kv_per_min: float = spec(unit="1/min", positive=True, max=20000.0, runtime=True,
                             doc="position-loop gain kv as the CNC shows it (Table 1: 625-6025)")
    k_FF: float = spec(1.0, min=0.0, max=1.5, runtime=True, doc="velocity feed-forward gain")
    k_p: float = spec(unit="V s/rad", positive=True, runtime=True, doc="velocity-loop proportional gain")
    k_i: float = spec(unit="V/rad", min=0.0, runtime=True, doc="velocity-loop integral gain")
    V_max: float = spec(unit="V", positive=True, runtime=True, doc="armature voltage limit")

    @classmethod
    def from_mapping(cls, mapping: dict[str, Any], prefix: str = "controller.") -> "CascadeGains":
        """Build from the nested mapping under ``prefix``, validated."""
        gains: CascadeGains = build(cls, mapping, prefix)
        return gains

    @property
    def kv(self) -> float:
        """kv in SI [1/s]."""
        return self.kv_per_min * KV_PER_MIN_TO_PER_S


#: rows of :attr:`CascadeParams.table`, in the compiled loops' order
_KV, _K_FF, _K_P, _K_I, _V_MAX, _H, _R, _K_E, _I_MAX = range(9)


@dataclass(frozen=True)
class CascadeParams:
    """The parameters of R cascade loops, one column per row, each field of shape (R,).

    Attributes
    ----------
    kv : position-loop gain [1/s]
    k_FF : velocity feed-forward gain [-]
    k_p : velocity-loop proportional gain [V s/rad]
    k_i : velocity-loop integral gain [V/rad]
    V_max : armature voltage limit [V]
    h : screw ratio p / 2π [m/rad]
    R : armature resistance [ohm] (0: no current-limit window)
    k_e : back-EMF constant [V s/rad]
    i_max : amplifier current limit [A] (inf: none)
    T : control period of the loops [s] (one for all rows)
    """

    kv: FloatArray
    k_FF: FloatArray
    k_p: FloatArray
    k_i: FloatArray
    V_max: FloatArray
    h: FloatArray
    R: FloatArray
    k_e: FloatArray
    i_max: FloatArray
    T: float
    #: the fields stacked (9, R) for the compiled loops
    table: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.T <= 0 or np.any(self.h <= 0):
            raise ValueError("control period and screw ratio must be positive")
        cols = np.broadcast_arrays(self.kv, self.k_FF, self.k_p, self.k_i, self.V_max, self.h, self.R, self.k_e,
                                   self.i_max)
        object.__setattr__(self, "table", np.ascontiguousarray(np.array(cols, dtype=np.float64)))

    @property
    def rows(self) -> int:
        """R, the number of loops."""
        return int(self.table.shape[1])

    @classmethod
    def of(cls, gains: CascadeGains | Sequence[CascadeGains], h: float | Sequence[float], T: float,
           R: float | Sequence[float] = 0.0, k_e: float | Sequence[float] = 0.0,
           i_max: float | Sequence[float] = math.inf) -> "CascadeParams":
        """The parameters of one loop per gain set; the plant constants per row or shared."""
        g = [gains] if isinstance(gains, CascadeGains) else list(gains)
        n = len(g)

        def col(v: float | Sequence[float]) -> FloatArray:
            return np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)).copy()
        return cls(kv=np.array([x.kv for x in g]), k_FF=np.array([x.k_FF for x in g]),
                   k_p=np.array([x.k_p for x in g]), k_i=np.array([x.k_i for x in g]),
                   V_max=np.array([x.V_max for x in g]), h=col(h), R=col(R), k_e=col(k_e), i_max=col(i_max), T=T)


@numba.njit(cache=True)
def omega_ref_row(P: FloatArray, r: int, x_ref: float, v_set: float, x_meas: float) -> float:
    """The position loop of row r of the table P (:attr:`CascadeParams.table`): ω_ref [rad/s]."""
    w = (P[_KV, r] * (x_ref - x_meas) + P[_K_FF, r] * v_set) / P[_H, r]
    return 0.0 if math.isnan(w) else w       # an overflowed reference (inf - inf): standstill


@numba.njit(cache=True)
def pi_row(P: FloatArray, T: float, integral: FloatArray, r: int, omega_ref: float, omega: float,
           V: FloatArray, saturated: BoolArray) -> None:
    """The velocity loop of row r over one period T: V[r], saturated[r] and integral[r] in place."""
    e = omega_ref - omega
    v_unsat = P[_K_P, r] * e + P[_K_I, r] * integral[r]
    emf, window = P[_K_E, r] * omega, P[_R, r] * P[_I_MAX, r]
    v = min(max(v_unsat, -P[_V_MAX, r], emf - window), P[_V_MAX, r], emf + window)
    sat = v != v_unsat
    V[r], saturated[r] = v, sat
    # an infinite error (an overflowed reference) saturates this tick, never the integrator
    if math.isfinite(e) and (not sat or math.copysign(1.0, e) != math.copysign(1.0, v_unsat)):
        integral[r] += e * T


@numba.njit(cache=True)
def _speed_reference(P: FloatArray, W: FloatArray, out: FloatArray) -> None:
    """ω_ref per row into ``out`` from W = [x_ref; v_set; x_meas] (3, R)."""
    for r in range(P.shape[1]):
        out[r] = omega_ref_row(P, r, W[0, r], W[1, r], W[2, r])


@numba.njit(cache=True)
def _velocity_loop(P: FloatArray, T: float, integral: FloatArray, W: FloatArray, V: FloatArray,
                   saturated: BoolArray) -> None:
    """One period of the PI per row, from W = [ω_ref; ω] (2, R); ``integral`` updated in place."""
    for r in range(P.shape[1]):
        pi_row(P, T, integral, r, W[0, r], W[1, r], V, saturated)


@numba.njit(cache=True)
def _cascade(P: FloatArray, T: float, integral: FloatArray, W: FloatArray, V: FloatArray,
             saturated: BoolArray) -> None:
    """Both loops per row, from W = [x_ref; v_set; x_meas; ω] (4, R)."""
    for r in range(P.shape[1]):
        pi_row(P, T, integral, r, omega_ref_row(P, r, W[0, r], W[1, r], W[2, r]), W[3, r], V, saturated)


def speed_reference(p: CascadeParams, x_ref: FloatArray, v_set: FloatArray, x_meas: FloatArray) -> FloatArray:
    """The position loop: ω_ref = (kv (x_ref - x_meas) + k_FF v_set) / h per row.

    Parameters
    ----------
    p : CascadeParams
        R loops.
    x_ref, v_set, x_meas : ndarray, shape (R,)
        Position setpoint [m], velocity setpoint [m/s], measured position [m].

    Returns
    -------
    ndarray, shape (R,)
        Speed reference at the motor [rad/s] (0 where it overflowed to NaN).
    """
    out = np.empty(p.rows)
    _speed_reference(p.table, _rows(p, x_ref, v_set, x_meas), out)
    return out


def velocity_loop(p: CascadeParams, integral: FloatArray, omega_ref: FloatArray, omega: FloatArray
                  ) -> tuple[FloatArray, FloatArray, BoolArray]:
    """The velocity loop over one period T: PI, voltage limit, current-limit window, conditional integration.

    Parameters
    ----------
    p : CascadeParams
        R loops.
    integral : ndarray, shape (R,)
        Integrator state ∫ e dt [rad] before the period (not modified).
    omega_ref, omega : ndarray, shape (R,)
        Speed reference and measured motor speed [rad/s].

    Returns
    -------
    integral : ndarray, shape (R,)
        Integrator state after the period [rad].
    V : ndarray, shape (R,)
        Armature voltage [V].
    saturated : ndarray of bool, shape (R,)
        Whether the voltage limit or the current-limit window clipped it.
    """
    I = np.array(integral, dtype=np.float64)
    V = np.empty(p.rows)
    sat = np.empty(p.rows, dtype=np.bool_)
    _velocity_loop(p.table, p.T, I, _rows(p, omega_ref, omega), V, sat)
    return I, V, sat


def cascade_update(p: CascadeParams, integral: FloatArray, x_ref: FloatArray, v_set: FloatArray,
                   x_meas: FloatArray, omega: FloatArray) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Both loops over one period T (the NC closes the velocity loop): shapes and units as
    :func:`speed_reference` and :func:`velocity_loop`; returns (integral', V, saturated)."""
    I = np.array(integral, dtype=np.float64)
    V = np.empty(p.rows)
    sat = np.empty(p.rows, dtype=np.bool_)
    _cascade(p.table, p.T, I, _rows(p, x_ref, v_set, x_meas, omega), V, sat)
    return I, V, sat


def _rows(p: CascadeParams, *inputs: FloatArray) -> FloatArray:
    """The inputs stacked (n_inputs, R), each broadcast to the R rows."""
    W = np.empty((len(inputs), p.rows))
    for i, a in enumerate(inputs):
        W[i] = a
    return W


@dataclass(frozen=True, kw_only=True)
class ControlOutput:
    """One period's result of :meth:`CascadeController.update`.

    Attributes
    ----------
    voltage : armature voltage V_a [V], after the voltage limit and the current-limit window
    saturated : whether a limit clipped it
    following_error : x_ref - x_meas [m]
    """

    voltage: float
    saturated: bool
    following_error: float   # x_ref - x_meas [m]


class CascadeController:
    """One axis (R = 1 of the control law): holds its parameters and the velocity-loop integrator."""

    def __init__(self, gains: CascadeGains, h: float, T: float, R: float = 0.0,
                 k_e: float = 0.0, i_max: float = math.inf) -> None:
        if T <= 0 or h <= 0:
            raise ValueError("control period and screw ratio must be positive")
        self.h, self.T = h, T
        self.R, self.k_e, self.i_max = R, k_e, i_max
        self.gains = gains
        self._integral = np.zeros(1)      # ∫ e dt [rad]
        # work arrays of the compiled loops: the loops take rows, the axis has floats
        self._W = np.zeros((4, 1))
        self._V = np.zeros(1)
        self._sat = np.zeros(1, dtype=np.bool_)
        self._warm_up()

    def _warm_up(self) -> None:
        """Each compiled loop once on scratch arrays: a process's first call loads numba's cache
        (or compiles, 0.2 s to seconds), which must happen at start-up, not in the first control
        period of a realtime run. The integrator is untouched."""
        W, V, sat, I = np.zeros((4, 1)), np.zeros(1), np.zeros(1, dtype=np.bool_), np.zeros(1)
        _speed_reference(self.params.table, W, V)
        _velocity_loop(self.params.table, self.T, I, W, V, sat)
        _cascade(self.params.table, self.T, I, W, V, sat)

    @property
    def gains(self) -> CascadeGains:
        """The gains in use; setting them takes effect from the next period, the integrator kept."""
        return self._gains

    @gains.setter
    def gains(self, gains: CascadeGains) -> None:
        """New gains from the next period on; the integrator is kept (bumpless)."""
        self._gains = gains
        self.params = CascadeParams.of(gains, self.h, self.T, self.R, self.k_e, self.i_max)

    @property
    def integral(self) -> float:
        """The velocity-loop integrator ∫ e dt [rad]."""
        return float(self._integral[0])

    def reset(self) -> None:
        """Zero the velocity-loop integrator."""
        self._integral[0] = 0.0

    def speed_reference(self, x_ref: float, v_set: float, x_meas: float) -> float:
        """The position loop: ω_ref = (kv (x_ref - x_meas) + k_FF v_set) / h [rad/s]."""
        W = self._W
        W[0, 0], W[1, 0], W[2, 0] = x_ref, v_set, x_meas
        _speed_reference(self.params.table, W, self._V)
        return float(self._V[0])

    def voltage(self, omega_ref: float, omega: float) -> tuple[float, bool]:
        """The velocity loop, one period T: the armature voltage [V] and whether it saturated."""
        W = self._W
        W[0, 0], W[1, 0] = omega_ref, omega
        _velocity_loop(self.params.table, self.T, self._integral, W, self._V, self._sat)
        return float(self._V[0]), bool(self._sat[0])

    def update(self, x_ref: float, v_set: float, x_meas: float, omega: float) -> ControlOutput:
        """Both loops, one period T (the NC closes the velocity loop)."""
        W = self._W
        W[0, 0], W[1, 0], W[2, 0], W[3, 0] = x_ref, v_set, x_meas, omega
        _cascade(self.params.table, self.T, self._integral, W, self._V, self._sat)
        return ControlOutput(voltage=float(self._V[0]), saturated=bool(self._sat[0]),
                             following_error=x_ref - x_meas)
