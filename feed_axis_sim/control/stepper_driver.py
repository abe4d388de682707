"""Pulse-and-direction stepper driver: pulse count -> phase voltages for the micro-stage.

The translator keeps an up/down step counter n (pulses with the direction applied) and
sets the electrical excitation angle::

    α(n) = φ_0 + n · (π/2) / microsteps,      φ_0 = π/4 (home detent, both phases positive)

so the rotor detent, where p θ_m + φ_0 = α, advances by 1.8° / microsteps per pulse
(5 µm / microsteps of table travel with the 1 mm lead).

Two output stages (``mode``):

* ``voltage`` (default, the paper's drive): constant-voltage (L/R) bipolar drive at the
  rated phase voltage, u = √2 V_rated (cos α, sin α), i.e. ±V_rated on both phases in full
  step. Chosen because eq. (1) takes phase voltages as inputs, Table 1 gives the rated
  voltage 1.77 V (= R I_rated), and the paper's observation (3) credits "electrical damping"
  for the quick settling: the back-EMF drives damping currents through R only when the
  voltage, not the current, is imposed.
* ``chopper``: current-regulated drive (averaged PWM) from a supply ``V_supply``: a
  proportional current regulator with back-EMF-free feed-forward,
  u = clip(R i* + K_i (i* - i), ±V_supply), i* = √2 I_rated (cos α, sin α). Ideal choppers
  suppress the electrical damping; the regulator is discrete (updated each call), so call
  it at >= 10 kHz and keep K_i h / L < 1.

Two full-step excitations (``excitation``):

* ``two_phase`` (default): both phases on, u = √2 V_rated (cos α, sin α), α = π/4 + n π/2: the
  drive the catalogue's holding torque T_H = √2 K_t I_rated (Table 1, "maximum excitation
  torque") refers to, and the one the shipped Stribeck and lead-error values were identified
  with.
* ``one_phase`` (wave drive): one phase at a time at ±V_rated, α = n π/2. Seed 001's text reads
  this way ("when power is applied but no pulse is given, the system remains in the aligned
  state. Upon receiving a pulse, the stator in State 2 generates a magnetomotive force"), and
  so does its eq. (1) as printed, sin(p θ_m) with no offset: phase A alone holds the rotor at
  θ_m = 0. The stage's home detent and its rest currents follow the excitation
  (``StepperStage(params, excitation)``).

Both reproduce Fig. 5 with the shipped values (10 µm: 1.69 / -0.7 mm/s, 20 µm: 1.77 / -0.3
mm/s): two phases 1.681 / -0.738 and 1.725 / -0.247, one phase 1.727 / -0.747 and
1.752 / -0.271 (RMS of the four 0.040 and 0.034 mm/s; the unknowns were identified with two
phases on and not refitted). Halving V_rated separates them: the 10 µm peak rises with two
phases (1.681 -> 1.751 mm/s) and falls with one (1.727 -> 1.721), as an independent one-phase
model's does (test/models/test_stepper_stage.py).

Microstepping uses the sine/cosine table with the full-step points unchanged (the per-phase
amplitude is √2 times the rated value, at the full-step positions each phase carries the
rated value; at the phase-aligned microsteps one phase carries √2 I_rated).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence, overload

import numba
import numpy as np

from feed_axis_sim.params import ParameterError, build, spec
from feed_axis_sim.typing import FloatArray, IntArray

__all__ = ["StepperDriverParams", "StepperDriver", "PulseTrain", "ideal_position",
           "excitation_angle", "excitation_direction", "driver_table", "phase_voltages", "DRIVER_FIELDS"]

PHI_0 = math.pi / 4.0


@dataclass(frozen=True, kw_only=True)
class StepperDriverParams:
    """Driver settings (the ``driver`` group of config/stepper_stage.yaml)."""

    mode: str = spec("voltage", choices=("voltage", "chopper"), doc="output stage")
    excitation: str = spec("two_phase", choices=("two_phase", "one_phase"),
                           doc="full-step excitation: both phases on at the rated voltage (current), the "
                               "catalogue's holding-torque drive, or one phase at a time (wave drive), as "
                               "seed 001's text and its eq. (1) read; the stage's home detent follows it")
    microsteps: int = spec(1, positive=True, doc="microsteps per full step (1 = full step)")
    V_rated: float = spec(1.77, unit="V", positive=True,
                          doc="phase voltage of the voltage drive (Table 1 rated voltage)")
    I_rated: float = spec(1.5, unit="A", positive=True, doc="chopper current setting (Table 1)")
    R: float = spec(1.18, unit="ohm", positive=True, doc="phase resistance for the feed-forward")
    V_supply: float = spec(24.0, unit="V", positive=True, doc="chopper supply voltage")
    K_i: float = spec(5.0, unit="V/A", min=0.0, doc="chopper current-regulator gain")

    @classmethod
    def from_mapping(cls, driver: Mapping[str, Any]) -> "StepperDriverParams":
        """The settings of the ``driver`` group (its mapping); :class:`ParameterError` when invalid."""
        params: StepperDriverParams = build(cls, driver, "driver.")
        return params

    def __post_init__(self) -> None:
        if self.mode == "chopper" and self.V_supply < self.R * self.I_rated * math.sqrt(2.0):
            raise ParameterError("driver.V_supply", "below the voltage the chopper needs for "
                                 f"the rated current ({self.R * self.I_rated * math.sqrt(2):.3g} V)")


#: the excitation angle at home (step counter 0) per excitation: both phases positive, or phase A
HOME = {"two_phase": PHI_0, "one_phase": 0.0}


def excitation_angle(step_count: int, microsteps: int = 1, excitation: str = "two_phase") -> float:
    """Electrical excitation angle α(n) [rad] for the signed step counter n:
    α = α_0 + n (π/2) / microsteps, α_0 = π/4 (two phases on) or 0 (one phase on)."""
    return float(_angle(int(step_count), float(microsteps), HOME[excitation]))


#: the rows of a driver table (:func:`driver_table`), one column per driver
DRIVER_FIELDS = ("chopper", "amplitude", "microsteps", "V_rated", "I_rated", "R", "V_supply", "K_i", "home")
_CHOPPER, _AMP, _MICRO, _V, _I, _R, _VS, _KI, _HOME = range(len(DRIVER_FIELDS))


def driver_table(params: StepperDriverParams | Sequence[StepperDriverParams]) -> FloatArray:
    """The drivers' settings as the compiled law reads them, shape (9, R): the rows of
    :data:`DRIVER_FIELDS` (chopper 1.0 / voltage 0.0, the excitation's amplitude |u| / V_rated
    and home angle), one column per driver."""
    rows = [params] if isinstance(params, StepperDriverParams) else list(params)
    out = np.empty((len(DRIVER_FIELDS), len(rows)))
    for r, p in enumerate(rows):
        two = p.excitation == "two_phase"
        out[:, r] = (1.0 if p.mode == "chopper" else 0.0, math.sqrt(2.0) if two else 1.0, float(p.microsteps),
                     p.V_rated, p.I_rated, p.R, p.V_supply, p.K_i, HOME[p.excitation])
    return out


@numba.njit(cache=True)
def _angle(n: int, microsteps: float, home: float) -> float:
    return home + n * (0.5 * math.pi) / microsteps


@numba.njit(cache=True)
def excitation_direction(D: FloatArray, r: int, n: int) -> tuple[float, float]:
    """(cos α, sin α) of driver r (column r of the table D, :func:`driver_table`) at step
    counter n, the full-step table snapped to exact ±1/√2 or 0, ±1 (no rounding ripple in
    the voltages). A pure function of n: a caller keeps it until the counter moves."""
    a = _angle(n, D[_MICRO, r], D[_HOME, r])
    ca, sa = math.cos(a), math.sin(a)
    if D[_MICRO, r] == 1.0:
        if D[_AMP, r] != 1.0:                   # two phases on
            ca, sa = math.copysign(math.sqrt(0.5), ca), math.copysign(math.sqrt(0.5), sa)
        else:
            ca, sa = float(round(ca)), float(round(sa))
    return ca, sa


@numba.njit(cache=True)
def phase_voltages(D: FloatArray, r: int, ca: float, sa: float, ia: float, ib: float) -> tuple[float, float]:
    """The output stage of driver r (column r of the table D, :func:`driver_table`): the phase
    voltages u_a, u_b [V] for the excitation direction (cos α, sin α)
    (:func:`excitation_direction`) and the measured phase currents [A] (chopper)."""
    if D[_CHOPPER, r] == 0.0:
        k = D[_AMP, r] * D[_V, r]
        return k * ca, k * sa
    k = D[_AMP, r] * D[_I, r]
    Vs = D[_VS, r]
    i_ref = k * ca
    ua = min(max(D[_R, r] * i_ref + D[_KI, r] * (i_ref - ia), -Vs), Vs)
    i_ref = k * sa
    ub = min(max(D[_R, r] * i_ref + D[_KI, r] * (i_ref - ib), -Vs), Vs)
    return ua, ub


@overload
def ideal_position(pulse_count: int, lead: float = ..., full_steps_per_rev: int = ...,
                   microsteps: int = ...) -> float: ...


@overload
def ideal_position(pulse_count: IntArray, lead: float = ..., full_steps_per_rev: int = ...,
                   microsteps: int = ...) -> FloatArray: ...


def ideal_position(pulse_count: int | IntArray, lead: float = 1.0e-3,
                   full_steps_per_rev: int = 200, microsteps: int = 1) -> float | FloatArray:
    """Ideal table position [m] after ``pulse_count`` (signed) pulses from home.

    ``pulse_count · lead / (full_steps_per_rev · microsteps)``: 5 µm per full step for the
    1 mm lead and the 1.8° motor. ``pulse_count``: an int, or an array of counts (any shape),
    which gives the positions of the same shape.
    """
    scale = lead / (full_steps_per_rev * microsteps)
    if isinstance(pulse_count, np.ndarray):
        return pulse_count.astype(np.float64) * scale
    return pulse_count * scale



@dataclass(frozen=True)
class PulseTrain:
    """A pulse train: ``count`` pulses at ``frequency`` [Hz], the first at ``t_start`` [s].

    ``direction`` is +1 or -1 (the DIR input). Pulse k (k = 0..count-1) is at
    t_start + k / frequency.
    """

    frequency: float
    count: int
    direction: int = 1
    t_start: float = 0.0

    def __post_init__(self) -> None:
        if not (self.frequency > 0.0 and math.isfinite(self.frequency)):
            raise ValueError(f"pulse frequency must be > 0, got {self.frequency!r}")
        if self.count < 0:
            raise ValueError(f"pulse count must be >= 0, got {self.count!r}")
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction!r}")

    @property
    def duration(self) -> float:
        """count / frequency [s]: from the first pulse to one period after the last."""
        return self.count / self.frequency

    @property
    def t_last(self) -> float:
        """Time of the last pulse [s]."""
        return self.t_start + max(self.count - 1, 0) / self.frequency

    def count_at(self, t: float) -> int:
        """Signed number of pulses issued up to and including time t."""
        return int(_count_at(float(t), self.t_start, self.frequency, self.count, self.direction))

    def counts_at(self, t: FloatArray) -> IntArray:
        """:meth:`count_at` of every time of the array t [s], shape (n,), as int64."""
        out = np.empty(len(t), dtype=np.int64)
        _counts_at(np.ascontiguousarray(t, dtype=np.float64), self.t_start, self.frequency, self.count,
                   self.direction, out)
        return out


@numba.njit(cache=True)
def _count_at(t: float, t_start: float, frequency: float, count: int, direction: int) -> int:
    if t < t_start - 1e-12 or count == 0:
        return 0
    k = int(math.floor((t - t_start) * frequency + 1e-9)) + 1
    return direction * min(k, count)


@numba.njit(cache=True)
def _counts_at(t: FloatArray, t_start: float, frequency: float, count: int, direction: int,
               out: IntArray) -> None:
    for i in range(t.shape[0]):
        out[i] = _count_at(t[i], t_start, frequency, count, direction)


class StepperDriver:
    """Translator + output stage. Stateful: the step counter (and the last update time).

    Parameters
    ----------
    params : StepperDriverParams

    Call :meth:`update` with the cumulative signed pulse count of the pulse/dir input each
    control period; it returns the phase voltages ``[u_a, u_b]`` [V], shape (2,). The law is
    the compiled :func:`phase_voltages`, the one the batch's closed loop runs.
    """

    def __init__(self, params: StepperDriverParams | None = None) -> None:
        self.params = params if params is not None else StepperDriverParams()
        self._table = driver_table(self.params)
        self.reset()
        phase_voltages(self._table, 0, 1.0, 0.0, 0.0, 0.0)   # numba's cache loaded now, not at the first tick

    def reset(self, pulse_count: int = 0) -> None:
        """Power-on at the home detent (counter = pulse_count)."""
        self.count = int(pulse_count)
        self.t_last_update = 0.0
        self._dir = excitation_direction(self._table, 0, self.count)

    @property
    def amplitude(self) -> float:
        """|u| / V_rated = |i*| / I_rated of the excitation vector: √2 with two phases on (each
        phase at the rated value in full step), 1 with one phase on."""
        return float(self._table[_AMP, 0])

    def current_command(self) -> FloatArray:
        """Phase current set point i* [A], shape (2,) (chopper; nominal for voltage mode)."""
        k = self.amplitude * self.params.I_rated
        return np.array([k * self._dir[0], k * self._dir[1]])

    def update(self, pulse_count: int, t: float, currents: FloatArray | None = None) -> FloatArray:
        """Phase voltages [V], shape (2,), for the pulse counter value at time t [s].

        ``currents`` (the measured phase currents [A], shape (2,)) is needed in chopper mode.
        """
        n = int(pulse_count)
        if n != self.count:
            self.count = n
            self._dir = excitation_direction(self._table, 0, n)
        self.t_last_update = t
        ca, sa = self._dir
        if currents is None:
            if self.params.mode != "voltage":
                raise ValueError("chopper mode needs the measured phase currents")
            return np.array(phase_voltages(self._table, 0, ca, sa, 0.0, 0.0))
        return np.array(phase_voltages(self._table, 0, ca, sa, float(currents[0]), float(currents[1])))
