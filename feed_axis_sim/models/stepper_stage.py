"""Stepper-driven precision micro-stage: the component-refined model of seed paper 001.

Transmission chain (paper Figs. 1, 3, 4): two-phase hybrid stepper (Oriental Motor
PKP223D15, Table 1) -> coupling (torsional spring + damper, its inertia split between the
shafts) -> 1 mm-lead screw -> balls (contact spring k_n) -> nut + load (0.2 kg, Table 2).

State vector (8), :data:`STATE_NAMES`::

    x = [i_a, i_b, θ_m, ω_m, θ_s, ω_s, x_T, v_T]
         phase currents [A], motor angle/speed [rad, rad/s], screw angle/speed,
         table (nut + load) position [m] and velocity [m/s]

``x[6]`` (:data:`TABLE_POSITION`) is the table position, ``x[7]`` its velocity.
Input ``u = [u_a, u_b]``: the two phase voltages [V] (from
:class:`feed_axis_sim.control.stepper_driver.StepperDriver`).

Equations as implemented (paper numbering; φ = p θ_m + φ_0 the rotor-tooth angle)::

  (1)  L di_a/dt + R i_a = u_a + K_e ω_m sin φ
       L di_b/dt + R i_b = u_b - K_e ω_m cos φ
       T_em = -K_t (i_a sin φ - i_b cos φ)
       J_m-eq dω_m/dt + (B_m + B_c) ω_m - B_c ω_s + k_c θ_m = T_em + k_c θ_s
  (2)  J_s-eq dω_s/dt = k_c (θ_m - θ_s) + B_c (ω_m - ω_s) + k_n h (l + de/dθ_s)
                        - B_s ω_s - T_fs(ω_s)
  (3)  m_T dv_T/dt = -k_n h - b_n v_T - f_n(v_T)
  (4)  x_i = l θ_s,  e = C sin(2π x_i / T + φ_e),  h = x_T - x_i - e
  (5)  T_fs, f_n: Stribeck, δ = 2 (:func:`feed_axis_sim.models.friction.stribeck`)

Corrections of the printed text (see seeds/README.md): in the last line of eq. (1) the
bare θ_m on the left is k_c θ_m (the coupling spring pairing with k_c θ_s); in eq. (2) the
coupling damping acts on the speeds, B_c (ω_m - ω_s). l is the lead per radian,
lead / 2π (x_i = l θ_s with θ_s in rad). J_m-eq = J_m + s J_c, J_s-eq = J_s + (1 - s) J_c
(s = 0.5: "inertia distributed between the motor shaft and the lead screw shaft").
φ_0 = π/4 only moves the origin of θ_m to the home detent of the full-step drive with both
phases positive, so the stage starts at θ_m = θ_s = 0 (1.8° per full step, 5 µm per step).
K_e = K_t (SI) is the torque constant with both phases energised: the catalogue holding
torque is T_H = √2 K_t I_rated (two phases on), K_t = 0.0448 N m/A.

Integration (:meth:`StepperStage.step`): Lawson's integrating-factor Runge-Kutta of order
4 (Lawson 1967; Hochbruck & Ostermann 2010). The model splits into a constant linear part
A (R/L, every spring and damper, the ideal screw kinematics) and a small nonlinear rest
(tooth-angle torque and back-EMF, lead error, friction). A is integrated exactly through
exp(A h): the stiff parts - the 1.8 kHz, almost undamped coupling mode (ζ ≈ 1e-4) and the
0.8 ms electrical time constant - cost neither stability nor phase accuracy, while classic
RK4 at the 0.1 ms sample step would damp the coupling mode by ~1.3 % per step. The
rest is handled by RK4 to fourth order (step-halving ratio ≈ 16, see the tests). The
largest remaining explicit eigenvalue is the regularised friction slope at zero speed
(F_s / v_eps / mass); ``h_max`` keeps each internal step below its stability limit,
:meth:`step` sub-steps automatically for larger h.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numba
import numpy as np
import scipy.linalg

from feed_axis_sim.models.base import DivergenceError, DriveSignals
from feed_axis_sim.typing import FloatArray
from feed_axis_sim.params import build, spec

__all__ = [
    "MotorParams", "CouplingParams", "ScrewParams", "NutParams", "LeadErrorParams",
    "ScrewFrictionParams", "NutFrictionParams", "StepperStageParams",
    "StepperStage", "STATE_NAMES", "TABLE_POSITION", "TABLE_VELOCITY",
    "CONVENTIONAL_STATE_NAMES", "PHI_0", "HOME_ANGLE", "lawson_rk4_steps", "in_envelope", "signals_row",
]

STATE_NAMES = ("i_a", "i_b", "theta_m", "omega_m", "theta_s", "omega_s", "x_T", "v_T")
TABLE_POSITION = 6
TABLE_VELOCITY = 7
CONVENTIONAL_STATE_NAMES = ("x", "v")


def _divergence_text(x: FloatArray, u: FloatArray, h: float) -> str:
    """One line (the CLI prints it as is): the state by name, the phase voltages, what to change."""
    state = ", ".join(f"{n} {v:.3g}" for n, v in zip(STATE_NAMES, x))
    return (f"stepper stage diverged (h = {h:g} s, phase voltages {float(u[0]):.3g} / {float(u[1]):.3g} V): "
            f"{state}; lower the phase voltages (driver.V_rated) or shorten plant.h_max")
#: origin of θ_m: the home detent of the two-phase-on full-step drive (i_a = i_b > 0)
PHI_0 = math.pi / 4.0
#: the rotor-tooth angle φ at θ_m = 0 for each excitation of the driver
#: (``driver.excitation``): the home detent of phase A alone is φ = 0 (eq. 1 as printed,
#: sin(p θ_m): "the aligned state"), of both phases positive φ = π/4
HOME_ANGLE = {"two_phase": PHI_0, "one_phase": 0.0}


# --- parameters ---------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class MotorParams:
    """Two-phase hybrid stepper, eq. (1); values of Table 1 (Oriental Motor PKP223D15)."""

    T_hold: float = spec(0.095, unit="N m", positive=True,
                         doc="maximum excitation (holding) torque, two phases at rated current")
    I_rated: float = spec(1.5, unit="A", positive=True, doc="rated current per phase")
    R: float = spec(1.18, unit="ohm", positive=True, doc="winding resistance per phase")
    L: float = spec(0.96e-3, unit="H", positive=True, doc="winding inductance per phase")
    p: int = spec(50, positive=True, doc="number of rotor teeth")
    J_m: float = spec(1.0e-6, unit="kg m^2", positive=True, doc="rotor moment of inertia")
    V_rated: float = spec(1.77, unit="V", positive=True, doc="rated voltage per phase")
    B_m: float = spec(1.0e-5, unit="N m s/rad", min=0.0, doc="rotor viscous damping")

    @property
    def K_t(self) -> float:
        """Torque constant [N m/A]: T_hold = √2 K_t I_rated (both phases energised)."""
        return self.T_hold / (math.sqrt(2.0) * self.I_rated)

    @property
    def K_e(self) -> float:
        """Back-EMF constant [V s/rad], equal to K_t in SI."""
        return self.K_t

    @property
    def full_steps_per_rev(self) -> int:
        """4 p full steps per revolution (1.8° for p = 50)."""
        return 4 * self.p


@dataclass(frozen=True, kw_only=True)
class CouplingParams:
    """Coupling: torsional spring + damper (Fig. 3), Table 2."""

    J_c: float = spec(3.0e-7, unit="kg m^2", min=0.0, doc="coupling moment of inertia")
    k_c: float = spec(44.0, unit="N m/rad", positive=True, doc="torsional stiffness")
    B_c: float = spec(1.0e-6, unit="N m s/rad", min=0.0, doc="torsional damping")
    split: float = spec(0.5, min=0.0, max=1.0, doc="share of J_c on the motor shaft")


@dataclass(frozen=True, kw_only=True)
class ScrewParams:
    """Lead screw shaft, eq. (2), Table 2."""

    J_s: float = spec(3.36e-7, unit="kg m^2", positive=True, doc="screw shaft moment of inertia")
    B_s: float = spec(1.0e-5, unit="N m s/rad", min=0.0, doc="rotational damping of the screw")
    lead: float = spec(1.0e-3, unit="m/rev", positive=True, doc="lead")


@dataclass(frozen=True, kw_only=True)
class NutParams:
    """Nut + load on the ball contact spring, eq. (3)."""

    m_T: float = spec(0.2, unit="kg", positive=True, doc="mass of nut and load (Table 2)")
    k_n: float = spec(1.5e4, unit="N/m", positive=True, doc="ball contact stiffness (Table 2)")
    b_n: float = spec(11.31, unit="N s/m", min=0.0,
                      doc="translational damping of the nut on its guide (identified)")


@dataclass(frozen=True, kw_only=True)
class LeadErrorParams:
    """Sinusoidal lead (geometric) error, eq. (4): e = C sin(2π x_i / T + φ)."""

    C: float = spec(1.0e-6, unit="m", min=0.0, doc="amplitude")
    T: float = spec(1.0e-3, unit="m", positive=True, doc="period (one screw turn)")
    phi: float = spec(0.0, unit="rad", doc="initial phase")


@dataclass(frozen=True, kw_only=True)
class ScrewFrictionParams:
    """Stribeck friction torque of the screw rotation, eq. (5), first line."""

    T_cs: float = spec(1.0e-3, unit="N m", min=0.0, doc="Coulomb friction torque")
    T_ss: float = spec(1.5e-3, unit="N m", min=0.0, doc="static friction torque")
    omega_ss: float = spec(0.6, unit="rad/s", positive=True, doc="characteristic (Stribeck) speed")
    delta_s: float = spec(2.0, positive=True, doc="exponent (paper: 2)")
    omega_eps: float = spec(0.2, unit="rad/s", positive=True, doc="zero-speed regularisation")


@dataclass(frozen=True, kw_only=True)
class NutFrictionParams:
    """Stribeck friction force of the nut translation, eq. (5), second line."""

    f_cn: float = spec(0.0153, unit="N", min=0.0, doc="Coulomb friction force")
    f_sn: float = spec(0.02295, unit="N", min=0.0, doc="static friction force")
    v_sn: float = spec(1.0e-4, unit="m/s", positive=True, doc="characteristic (Stribeck) speed")
    delta_n: float = spec(2.0, positive=True, doc="exponent (paper: 2)")
    v_eps: float = spec(1.0e-5, unit="m/s", positive=True, doc="zero-speed regularisation")


@dataclass(frozen=True, kw_only=True)
class StepperStageParams:
    """All plant parameters of the micro-stage (nested groups as in config/stepper_stage.yaml)."""

    motor: MotorParams = MotorParams()
    coupling: CouplingParams = CouplingParams()
    screw: ScrewParams = ScrewParams()
    nut: NutParams = NutParams()
    lead_error: LeadErrorParams = LeadErrorParams()
    screw_friction: ScrewFrictionParams = ScrewFrictionParams()
    nut_friction: NutFrictionParams = NutFrictionParams()
    h_max: float = spec(1.0e-4, unit="s", positive=True,
                        doc="largest internal integration step (sub-steps above it)")

    @classmethod
    def from_mapping(cls, plant: Mapping[str, Any]) -> "StepperStageParams":
        """Build from the nested ``plant`` mapping of the parameter file."""
        params: StepperStageParams = build(cls, plant, "plant.")
        return params

    # --- derived quantities (SI) ---------------------------------------------------------
    @property
    def l(self) -> float:
        """Lead per radian l = lead / 2π [m/rad], eq. (4)."""
        return self.screw.lead / (2.0 * math.pi)

    @property
    def J_m_eq(self) -> float:
        """Motor-side inertia J_m + s J_c [kg m^2] (s the coupling's inertia split)."""
        return self.motor.J_m + self.coupling.split * self.coupling.J_c

    @property
    def J_s_eq(self) -> float:
        """Screw-side inertia J_s + (1 - s) J_c [kg m^2]."""
        return self.screw.J_s + (1.0 - self.coupling.split) * self.coupling.J_c

    @property
    def step_length(self) -> float:
        """Table travel per full step [m] (5 µm)."""
        return self.screw.lead / self.motor.full_steps_per_rev

    @property
    def m_eq(self) -> float:
        """Rigid-body equivalent mass at the table [kg]: m_T + (J_m + J_c + J_s) / l²."""
        return self.nut.m_T + (self.motor.J_m + self.coupling.J_c + self.screw.J_s) / self.l ** 2

    @property
    def c_eq(self) -> float:
        """Linear (viscous) friction of the rigid axis at the table [N s/m]: b_n + (B_m + B_s)/l²."""
        return self.nut.b_n + (self.motor.B_m + self.screw.B_s) / self.l ** 2

    def replace(self, **groups: object) -> "StepperStageParams":
        """A copy with fields of groups changed: ``p.replace(nut={'b_n': 5.0})``; a group given
        as an object (``p.replace(nut=NutParams(...))``) replaces the whole group."""
        import dataclasses
        kw: dict[str, Any] = {}      # group name -> its new group object
        for g, changes in groups.items():
            if isinstance(changes, dict):
                kw[g] = dataclasses.replace(getattr(self, g), **changes)
            else:
                kw[g] = changes
        return dataclasses.replace(self, **kw)


# --- refined plant ----------------------------------------------------------------------------

class StepperStage:
    """The component-refined micro-stage, eqs. (1)-(5); see the module docstring.

    Parameters
    ----------
    params : StepperStageParams
    excitation : {"two_phase", "one_phase"}
        The driver's excitation (``driver.excitation``), which fixes the origin of θ_m: the
        home detent, φ_0 = π/4 with both phases on, 0 with phase A alone (:data:`HOME_ANGLE`),
        and the currents at rest there.
    """

    state_names = STATE_NAMES
    input_names = ("u_a", "u_b")

    def __init__(self, params: StepperStageParams | None = None, excitation: str = "two_phase") -> None:
        if excitation not in HOME_ANGLE:
            raise ValueError(f"excitation must be one of {', '.join(HOME_ANGLE)}, got {excitation!r}")
        self.excitation = excitation
        self._phi0 = HOME_ANGLE[excitation]
        self.params = params = params if params is not None else StepperStageParams()
        m, n = params.motor, params.nut
        le, sf, nf = params.lead_error, params.screw_friction, params.nut_friction
        self._L = m.L
        self._Ke = m.K_e
        self._Kt = m.K_t
        self._p = float(m.p)
        self._Jm = params.J_m_eq
        self._Js = params.J_s_eq
        self._l = params.l
        self._kn = n.k_n
        self._mT = n.m_T
        self._C = le.C
        self._w_e = 2.0 * math.pi * params.l / le.T   # de/dθ_s = C w_e cos(w_e θ_s + φ)
        self._phi_e = le.phi
        self._sf = (sf.T_cs, sf.T_ss, sf.omega_ss, sf.delta_s, sf.omega_eps)
        self._nf = (nf.f_cn, nf.f_sn, nf.v_sn, nf.delta_n, nf.v_eps)
        self._h_max = params.h_max
        # constants of the compiled step, in the order _nonlinear_nb reads them
        self._consts = np.array([self._p, self._phi0, self._Kt, self._Ke, self._w_e, self._phi_e, self._C,
                                 self._kn, self._l, *self._sf, *self._nf, self._L, self._Jm, self._Js,
                                 self._mT])
        self._cache: dict[float, tuple[FloatArray, FloatArray]] = {}
        self.A = self._linear_part()
        # load the compiled signals now (numba's cache), not at a node's first observed tick
        signals_row(self.initial_state(), 0.0, 0.0, self._consts)

    def _linear_part(self) -> FloatArray:
        """Constant linear part A of f(x,u) = A x + N(x,u) (8x8)."""
        p = self.params
        m, c, s, n = p.motor, p.coupling, p.screw, p.nut
        Jm, Js, l, kn = self._Jm, self._Js, self._l, n.k_n
        A = np.zeros((8, 8))
        A[0, 0] = A[1, 1] = -m.R / m.L
        A[2, 3] = 1.0
        A[3, 2], A[3, 3], A[3, 4], A[3, 5] = -c.k_c / Jm, -(m.B_m + c.B_c) / Jm, c.k_c / Jm, c.B_c / Jm
        A[4, 5] = 1.0
        # eq. (2) with the ideal-kinematics part of the contact spring: k_n (x_T - l θ_s) l
        A[5, 2], A[5, 3] = c.k_c / Js, c.B_c / Js
        A[5, 4], A[5, 5] = -(c.k_c + kn * l * l) / Js, -(c.B_c + s.B_s) / Js
        A[5, 6] = kn * l / Js
        A[6, 7] = 1.0
        A[7, 4], A[7, 6], A[7, 7] = kn * l / n.m_T, -kn / n.m_T, -n.b_n / n.m_T
        return A

    # --- model functions ---------------------------------------------------------------------
    def initial_state(self) -> FloatArray:
        """Powered at rest in the home detent: i_a = i_b = V_rated / R (two phases on) or
        i_a = V_rated / R, i_b = 0 (one phase on), spring relaxed (h = 0)."""
        i0 = self.params.motor.V_rated / self.params.motor.R
        return np.array([i0, i0 if self.excitation == "two_phase" else 0.0, 0.0, 0.0, 0.0, 0.0,
                         self.lead_error(0.0), 0.0])

    def lead_error(self, theta_s: float) -> float:
        """e(θ_s) of eq. (4) [m]."""
        return self._C * math.sin(self._w_e * theta_s + self._phi_e)

    def ideal_position(self, theta_s: float) -> float:
        """x_i = l θ_s of eq. (4) [m]."""
        return self._l * theta_s

    def _nonlinear(self, x: FloatArray, ua: float, ub: float) -> FloatArray:
        """N(x, u): the parts of eqs. (1)-(5) not in A (plain floats, one small array out)."""
        ia, ib, thm, wm, ths, ws, xT, vT = x
        ph = self._p * thm + self._phi0
        sp, cp = math.sin(ph), math.cos(ph)
        Tem = -self._Kt * (ia * sp - ib * cp)
        Ke_w = self._Ke * wm
        arg = self._w_e * ths + self._phi_e
        e = self._C * math.sin(arg)
        de = self._C * self._w_e * math.cos(arg)
        kn = self._kn
        h = xT - self._l * ths - e
        # T_fs, f_n of eq. (5), inlined for speed (same formula as friction.stribeck)
        Tc, Ts, wss, ds, weps = self._sf
        a = ws / wss
        Tfs = (Tc + (Ts - Tc) * math.exp(-(a * a if ds == 2.0 else abs(a) ** ds))) * math.tanh(ws / weps)
        fc, fs, vsn, dn, veps = self._nf
        a = vT / vsn
        fn = (fc + (fs - fc) * math.exp(-(a * a if dn == 2.0 else abs(a) ** dn))) * math.tanh(vT / veps)
        L = self._L
        return np.array((
            (ua + Ke_w * sp) / L,
            (ub - Ke_w * cp) / L,
            0.0,
            Tem / self._Jm,
            0.0,
            (kn * (h * de - e * self._l) - Tfs) / self._Js,
            0.0,
            (kn * e - fn) / self._mT,
        ))

    def derivatives(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """f(x, u) = dx/dt, shape (8,), of eqs. (1)-(5)."""
        xf: FloatArray = np.asarray(x, dtype=float)
        return self.A @ xf + self._nonlinear(xf, float(u[0]), float(u[1]))

    def _propagators(self, h: float) -> tuple[FloatArray, FloatArray]:
        """(e^{A h}, e^{A h/2}), cached per step h [s]."""
        P = self._cache.get(h)
        if P is None:
            E = scipy.linalg.expm(self.A * h)
            E2 = scipy.linalg.expm(self.A * (0.5 * h))
            P = (E, E2)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[h] = P
        return P

    def step_arrays(self, h: float) -> tuple[int, float, FloatArray, FloatArray, FloatArray]:
        """What :func:`lawson_rk4_steps` needs for a plant step h [s]: the internal steps k
        per plant step (h / k <= h_max), their length h / k, e^{A h/k}, e^{A h/(2k)} and the
        plant's constants."""
        k = 1 if h <= self._h_max * (1.0 + 1e-12) else int(math.ceil(h / self._h_max - 1e-9))
        E, E2 = self._propagators(h / k)
        return k, h / k, E, E2, self._consts

    def divergence_error(self, x: FloatArray, u: FloatArray, h: float) -> DivergenceError:
        """The error of a step of h [s] under u [V] that left the envelope at x (the state by
        name, the phase voltages, what to change)."""
        return DivergenceError(_divergence_text(x, u, h))

    def step(self, x: FloatArray, u: FloatArray, h: float) -> FloatArray:
        """Advance by h [s] with u held (ZOH); Lawson RK4, sub-stepped to h <= h_max.

        Parameters
        ----------
        x : ndarray, shape (8,)
        u : ndarray, shape (2,) phase voltages [V]
        h : float, step [s], > 0

        Returns
        -------
        ndarray, shape (8,)

        Raises
        ------
        DivergenceError
            If the state becomes non-finite or leaves its physical envelope.
        """
        return self.advance(x, u, h, 1)[0]

    def advance(self, x: FloatArray, u: FloatArray, h: float, n: int) -> tuple[FloatArray, FloatArray]:
        """n steps of h with u held (one control period of the plant node), in one call.
        Returns the state and the motoring energy of the period [J] (1,), trapezoidal at the step."""
        k, hs, E, E2, c = self.step_arrays(h)
        x = np.array(x, dtype=np.float64)
        e = lawson_rk4_steps(x, float(u[0]), float(u[1]), n * k, hs, E, E2, c, np.empty((8, 8)))
        if not in_envelope(x):
            raise self.divergence_error(x, u, h)
        return x, np.array([e])

    def electromagnetic_torque(self, x: FloatArray) -> float:
        """T_em of eq. (1) [N m]."""
        return float(signals_row(np.asarray(x, dtype=np.float64), 0.0, 0.0, self._consts)[1])

    def contact_deformation(self, x: FloatArray) -> float:
        """h = x_T - x_i - e of eq. (4) [m]."""
        return float(x[6]) - self._l * float(x[4]) - self.lead_error(float(x[4]))

    def electrical_power(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """u_a i_a + u_b i_b [W], one motor."""
        return np.array([signals_row(np.asarray(x, dtype=np.float64), float(u[0]), float(u[1]), self._consts)[2]])

    def signals(self, x: FloatArray, u: FloatArray) -> DriveSignals:
        """Drive signals (:func:`signals_row`); ``motor_current`` is the current-vector
        magnitude sqrt(i_a² + i_b²)."""
        x = np.asarray(x, dtype=np.float64)
        i, T, P = signals_row(x, float(u[0]), float(u[1]), self._consts)
        return DriveSignals(
            axis_position=np.array([x[6]]),
            axis_velocity=np.array([x[7]]),
            motor_speed=np.array([x[3]]),
            motor_current=np.array([i]),
            motor_torque=np.array([T]),
            load_position=np.array([x[6]]),
            electrical_power=np.array([P]),
        )


# --- the compiled step ---------------------------------------------------------------------
# Lawson RK4 is four evaluations of N and six 8x8 products per step: in numpy the call
# overhead dominates (~30 us); compiled it is about a microsecond, the same arithmetic as
# StepperStage._nonlinear (which stays the readable reference and serves derivatives()).
# The plant stage (advance, step) and the compiled closed loop (sim/stepper_loop) call the
# same kernels: lawson_rk4_steps, in_envelope, signals_row.

@numba.njit(cache=True)
def _nonlinear_nb(x: FloatArray, ua: float, ub: float, c: FloatArray, out: FloatArray) -> None:
    p, phi0, Kt, Ke, w_e, phi_e, C, kn, l = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]
    Tc, Ts, wss, ds, weps = c[9], c[10], c[11], c[12], c[13]
    fc, fs, vsn, dn, veps = c[14], c[15], c[16], c[17], c[18]
    L, Jm, Js, mT = c[19], c[20], c[21], c[22]
    ph = p * x[2] + phi0
    sp, cp = math.sin(ph), math.cos(ph)
    Tem = -Kt * (x[0] * sp - x[1] * cp)
    Ke_w = Ke * x[3]
    arg = w_e * x[4] + phi_e
    e = C * math.sin(arg)
    de = C * w_e * math.cos(arg)
    h = x[6] - l * x[4] - e
    a = x[5] / wss
    Tfs = (Tc + (Ts - Tc) * math.exp(-(a * a if ds == 2.0 else abs(a) ** ds))) * math.tanh(x[5] / weps)
    a = x[7] / vsn
    fn = (fc + (fs - fc) * math.exp(-(a * a if dn == 2.0 else abs(a) ** dn))) * math.tanh(x[7] / veps)
    out[0] = (ua + Ke_w * sp) / L
    out[1] = (ub - Ke_w * cp) / L
    out[2] = 0.0
    out[3] = Tem / Jm
    out[4] = 0.0
    out[5] = (kn * (h * de - e * l) - Tfs) / Js
    out[6] = 0.0
    out[7] = (kn * e - fn) / mT


@numba.njit(cache=True)
def _matvec(A: FloatArray, v: FloatArray, out: FloatArray) -> None:
    n = v.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += A[i, j] * v[j]
        out[i] = s


@numba.njit(cache=True)
def lawson_rk4_steps(x: FloatArray, ua: float, ub: float, n_steps: int, hs: float, E: FloatArray,
                     E2: FloatArray, c: FloatArray, W: FloatArray) -> float:
    """``n_steps`` Lawson RK4 steps of ``hs`` [s] on x (8,) in place, u held.

    Parameters
    ----------
    x : ndarray (8,)
        The state, advanced in place.
    ua, ub : float
        Phase voltages [V], held.
    n_steps, hs : int, float
        Internal steps and their length [s] (``hs <= h_max``: :meth:`StepperStage.step_arrays`).
    E, E2 : ndarray (8, 8)
        The exact propagators e^{A hs}, e^{A hs/2}.
    c : ndarray
        The plant's constants (:meth:`StepperStage.step_arrays`).
    W : ndarray (8, 8)
        Scratch.

    Returns
    -------
    float
        The motoring energy max(u.i, 0) integrated (trapezoid) over the steps [J].
    """
    m = x.shape[0]
    k1, k2, k3, k4, t, E2x, Ex, w = W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[7]
    h2, h6 = 0.5 * hs, hs / 6.0
    e = 0.0
    p0 = max(ua * x[0] + ub * x[1], 0.0)
    for _ in range(n_steps):
        _nonlinear_nb(x, ua, ub, c, k1)
        _matvec(E2, x, E2x)
        for i in range(m):
            t[i] = x[i] + h2 * k1[i]
        _matvec(E2, t, w)
        _nonlinear_nb(w, ua, ub, c, k2)
        for i in range(m):
            t[i] = E2x[i] + h2 * k2[i]
        _nonlinear_nb(t, ua, ub, c, k3)
        _matvec(E, x, Ex)
        _matvec(E2, k3, w)
        for i in range(m):
            t[i] = Ex[i] + hs * w[i]
        _nonlinear_nb(t, ua, ub, c, k4)
        _matvec(E, k1, w)            # E k1
        for i in range(m):
            t[i] = k2[i] + k3[i]
        _matvec(E2, t, k2)           # E2 (k2 + k3), k2 reused as output
        for i in range(m):
            x[i] = Ex[i] + h6 * (w[i] + 2.0 * k2[i] + k4[i])
        p1 = max(ua * x[0] + ub * x[1], 0.0)
        e += 0.5 * hs * (p0 + p1)
        p0 = p1
    return e


@numba.njit(cache=True)
def in_envelope(x: FloatArray) -> bool:
    """Whether the state is finite and its phase currents below 1 kA (a step that left
    this envelope diverged)."""
    return math.isfinite(x[0] + x[1] + x[3] + x[5] + x[7]) and abs(x[0]) < 1e3 and abs(x[1]) < 1e3


@numba.njit(cache=True)
def signals_row(x: FloatArray, ua: float, ub: float, c: FloatArray) -> tuple[float, float, float]:
    """The drive signals of state x (8,) under the phase voltages u [V]: the current-vector
    magnitude sqrt(i_a² + i_b²) [A], T_em of eq. (1) [N m] and u_a i_a + u_b i_b [W]."""
    ph = c[0] * x[2] + c[1]
    return math.hypot(x[0], x[1]), -c[2] * (x[0] * math.sin(ph) - x[1] * math.cos(ph)), ua * x[0] + ub * x[1]
