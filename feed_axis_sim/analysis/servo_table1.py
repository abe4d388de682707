"""Table 1 of seed paper 000 identified: the reference cycle and the loop gains the paper leaves out.

The paper's kv sweep (Section 7, Fig. 11, Table 1, eq. 22) runs on "the position command
depicted in Figure 8(a)" (not in the text) with a velocity feed-forward k_FF and velocity-loop
gains it does not give. This module fits those unknowns (:class:`Unknowns`) against Table 1's
τ, energy and static-error columns with the plant of ``config/servo_axis.yaml`` as it is
(catalogue values, f1 = 152 Hz identified):

* the reference cycle: the standstill at mid-stroke before the move (counted in τ), the move's
  travel D, feed v_max, acceleration a_max and jerk j_max (the project's jerk-limited profile,
  ``control/profiles.py``);
* the feed-forward gain k_FF and the velocity-loop P gain k_p of Fig. 3 (k_i at the file's
  integral time): Table 1's error zero crossing fixes the velocity loop's lag;
* the energy scale s: the paper's axis (its motor, friction, slide) draws a different energy
  per cycle than this plant, so the energy column is fitted up to one factor, s E_model
  (closed form per evaluation); eq. (22) uses ener_min / ener only, which s leaves unchanged.

Rows: Table 1 without the misprinted kv = 2500 row (its τ and energy repeat the 2725 row);
every other row is fitted (625, 1225, ... 6025), the rest validate (925, 1525, ... 5725).
Residuals are scaled by each column's span in Table 1 (τ 0.229 s, error 823 µm signed,
energy 1.610 kJ), so that the three columns weigh alike.

The definitions are those of :func:`feed_axis_sim.analysis.servo_studies.kv_sweep` (one
implementation): τ from the start of the cycle (the axis standing at mid-stroke) until the
slide reaches mid-stroke + 99 % of the travel; energy ∫ max(V_a i_a, 0) dt over the cycle;
static error x_set - x3 signed at the instant the setpoint arrives at the end of the move.
Their alternatives (:class:`Readings`, ``Table1Model.alternatives``) are evaluated at the
fitted point (docs/servo_table1.md).

``feed-axis-sim identify servo-table1 config/servo_axis.yaml`` runs :func:`identify_table1`
and writes ``config/servo_axis_table1.yaml`` (:func:`write_table1_file`).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import scipy.optimize

from feed_axis_sim.analysis.servo_studies import (TABLE1, servo_machine, cost_function, cycle_setpoints,
                                                  loop_spectral_radius, run_closed_loop_many)
from feed_axis_sim.params import RunConfig, parse_run_config, set_by_name
from feed_axis_sim.sim.servo_axis import ServoAxisMachine
from feed_axis_sim.typing import FloatArray

__all__ = [
    "MISPRINTED_KV", "ROWS", "FIT_KV", "VALIDATION_KV", "PAPER_SIGNED_ERROR_UM", "SPANS",
    "Unknowns", "Readings", "Table1Model", "Table1Fit",
    "table1_config", "evaluate", "residuals", "cost_residuals", "fit_table1", "table1_fit_at", "unknowns_of",
    "identify_table1", "report_table1", "write_table1_file", "START",
]

#: the Table 1 row whose τ and energy repeat the kv = 2725 row (a transcription slip)
MISPRINTED_KV = 2500.0
#: Table 1 without the misprinted row: (kv [1/min], error [µm], τ [s], energy [kJ], C [-])
ROWS: tuple[tuple[float, float, float, float, float], ...] = tuple(r for r in TABLE1 if r[0] != MISPRINTED_KV)
KV: tuple[float, ...] = tuple(float(r[0]) for r in ROWS)
#: every other row is fitted, the rest validate
FIT_KV: tuple[float, ...] = KV[0::2]
VALIDATION_KV: tuple[float, ...] = KV[1::2]

#: Table 1's error column with the sign its zero crossing implies (> 0: the slide lags its
#: target). The column falls 758 -> 41 µm to kv = 2425, is 5 µm at 2725 and rises again to
#: 65 µm at 3925 before falling: |e| of a signed error through zero. 2725 is read as -5 µm:
#: its neighbours' differences then run -71, -61, -46, -31, -19 µm per 300 1/min (smooth),
#: against -36, -41 with +5 µm; the zero crossing lies at ≈ 2690 1/min.
PAPER_SIGNED_ERROR_UM: tuple[float, ...] = tuple(float(r[1]) if r[0] < 2700 else -float(r[1]) for r in ROWS)

#: each column's span in Table 1: the residual scales (τ [s], signed error [µm], energy [kJ], C [-])
SPANS = {"tau_s": 1.548 - 1.319, "error_um": 758.0 + 65.0, "energy_kj": 4.558 - 2.948, "cost": 1.648 - 0.852}


@dataclass(frozen=True)
class Unknowns:
    """What Table 1 depends on and the paper does not give.

    Attributes
    ----------
    travel : float
        Reference move from mid-stroke towards the end of stroke [m] (Fig. 8a).
    v_max : float
        Feed of the move [m/s] (None: the file's, the rapid traverse).
    a_max : float
        Acceleration limit [m/s²].
    j_max : float
        Jerk limit [m/s³] (None: the file's; unused by the trapezoid profile).
    k_FF : float
        Velocity feed-forward gain of Fig. 3 [-].
    """

    travel: float
    v_max: float | None
    a_max: float
    j_max: float | None
    k_FF: float
    initial_dwell: float | None = None
    k_p: float | None = None
    k_i: float | None = None

    NAMES = ("travel", "v_max", "a_max", "j_max", "k_FF", "initial_dwell", "k_p", "k_i")
    #: the parameter each unknown is in the file
    PARAMETERS = {"travel": "setpoint.waypoints[0] - setpoint.start", "v_max": "setpoint.v_max",
                  "a_max": "setpoint.a_max", "j_max": "setpoint.j_max", "k_FF": "controller.k_FF",
                  "initial_dwell": "setpoint.initial_dwell", "k_p": "controller.k_p", "k_i": "controller.k_i"}
    UNITS = {"travel": "m", "v_max": "m/s", "a_max": "m/s^2", "j_max": "m/s^3", "k_FF": "-", "initial_dwell": "s",
             "k_p": "V s/rad", "k_i": "V/rad"}
    #: fit coordinates: ln of these, the others as they are
    LOG = ("travel", "v_max", "a_max", "j_max", "k_p", "k_i")

    def fitted(self) -> tuple[str, ...]:
        """The unknowns this set fits (the optional ones only when given)."""
        return tuple(n for n in self.NAMES if getattr(self, n) is not None)

    def vector(self) -> np.ndarray:
        """Fit coordinates of :meth:`fitted`: ln of the positive scales, k_FF and the dwell as they are."""
        return np.array([math.log(getattr(self, n)) if n in self.LOG else float(getattr(self, n))
                         for n in self.fitted()])

    def with_vector(self, z: Sequence[float] | np.ndarray) -> "Unknowns":
        """The unknowns at fit coordinates ``z`` (the same :meth:`fitted` set as this one)."""
        kw = {n: math.exp(float(v)) if n in self.LOG else float(v) for n, v in zip(self.fitted(), z)}
        return dataclasses.replace(self, **kw)

    def as_dict(self) -> dict[str, float]:
        """The :meth:`fitted` unknowns by name, in their units (:attr:`UNITS`)."""
        return {n: float(getattr(self, n)) for n in self.fitted()}


#: bounds of the fit (physical: the plant's half-stroke, its speed and current limits)
def _bounds(machine: ServoAxisMachine, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    p = machine.params
    half = min(p.limits.travel_max - p.setpoint.start, p.setpoint.start - p.limits.travel_min)
    # acceleration the current limit allows: k_T i_max h / J_reflected (friction aside)
    plant = machine.plant_model
    J = float(plant.M[0] + plant.M[1] + plant.M[2]) + float(plant.M[4] + plant.M[5]) * p.plant.h ** 2
    a_lim = p.plant.motor.k_T * p.plant.motor.i_max * p.plant.h / J
    lo = {"travel": 0.002, "v_max": 0.005, "a_max": 0.2, "j_max": 5.0, "k_FF": 0.0, "initial_dwell": 0.0, "k_p": 0.5,
          "k_i": 5.0}
    hi = {"travel": half, "v_max": p.limits.v_max, "a_max": a_lim, "j_max": 5.0e3, "k_FF": 1.2, "initial_dwell": 3.0,
          "k_p": 20.0, "k_i": 2000.0}
    return (np.array([math.log(lo[n]) if n in Unknowns.LOG else lo[n] for n in names]),
            np.array([math.log(hi[n]) if n in Unknowns.LOG else hi[n] for n in names]))


@dataclass(frozen=True)
class Readings:
    """Readings of the paper's terse definitions (Section 7); the defaults are the studies'.

    Attributes
    ----------
    tau_from : {"move_start", "cycle_start"}
        τ counted from the start of the move, or from the start of the cycle (t = 0, the axis
        standing at mid-stroke; the initial dwell counts).
    tau_target : {"travel", "end"}
        τ ends when the slide reaches mid-stroke + 99 % of the travel (``"travel"``), or 99 %
        of the end-of-stroke coordinate measured from the start of the stroke (``"end"``).
    energy : {"electrical", "mechanical"}
        Motoring intervals as V_a i_a > 0, or as T_M ω1 > 0
        (:meth:`~feed_axis_sim.analysis.servo_studies.ClosedLoopRun.motoring_energy`).
    error : {"arrival", "dwell_end"}
        Static error at the instant the setpoint arrives, or at the end of the dwell after it.
    """

    tau_from: str = "cycle_start"
    tau_target: str = "travel"
    energy: str = "electrical"
    error: str = "arrival"


@dataclass(frozen=True)
class Table1Model:
    """The model's Table 1 columns for one set of unknowns (rows in ``kv_per_min`` order)."""

    unknowns: Unknowns
    kv_per_min: tuple[float, ...]
    tau_s: np.ndarray
    error_um: np.ndarray          # signed, > 0: lagging
    energy_kj: np.ndarray
    saturated_fraction: np.ndarray
    #: the other readings of the definitions from the same runs: ``tau_end_s`` (99 % of the
    #: end-of-stroke coordinate), ``tau_move_s`` (from the start of the move, the initial dwell
    #: not counted), ``energy_mechanical_kj`` (intervals T_M ω1 > 0),
    #: ``error_dwell_end_um`` (at the end of the dwell after the move)
    alternatives: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)

    def cost(self) -> np.ndarray:
        """C of eq. (22) over these rows (|error|)."""
        return cost_function(np.abs(self.error_um), self.energy_kj, self.tau_s)


#: the profile of Table 1's move: a rapid positioning move with jerk-free (BRISK) acceleration, the
#: CNC's rapid-traverse mode; the short move is acceleration-limited (its peak sqrt(a D) stays below v_max)
PROFILE = "trapezoid"


def table1_config(cfg: RunConfig, u: Unknowns) -> RunConfig:
    """``cfg`` with the reference cycle and k_FF of ``u``: mid-stroke -> mid-stroke + travel -> back,
    the :data:`PROFILE` move (the file's v_max and j_max where ``u`` leaves them out)."""
    s = cfg.sections
    start = float(s["setpoint"]["start"])
    for name, value in (("setpoint.profile", PROFILE),
                        ("setpoint.waypoints", [start + u.travel, start]), ("setpoint.v_max", u.v_max),
                        ("setpoint.a_max", u.a_max), ("setpoint.j_max", u.j_max),
                        ("controller.k_FF", u.k_FF), ("setpoint.initial_dwell", u.initial_dwell),
                        ("controller.k_p", u.k_p),
                        ("controller.k_i", u.k_i if u.k_i is not None else None if u.k_p is None else
                         u.k_p * float(s["controller"]["k_i"]) / float(s["controller"]["k_p"]))):
        if value is not None:
            s = set_by_name(s, name, value)
    return parse_run_config(s, cfg.source)


def evaluate(cfg: RunConfig, candidates: Sequence[Unknowns], kv_per_min: Sequence[float] = KV,
             readings: Readings = Readings(), alternatives: bool = False) -> list[Table1Model]:
    """Table 1's columns for each candidate: all candidates x kv stepped together.

    Every row runs its candidate's own setpoint stream (sampled by that file's setpoint
    stage, as the node does), held at its end after its cycle; its energy is counted over
    its own cycle. The plant is ``cfg``'s (one set of node matrices for all rows).
    ``alternatives`` adds the other readings of the definitions (:class:`Table1Model`).
    """
    base = servo_machine(cfg)
    machines = [servo_machine(table1_config(cfg, u)) for u in candidates]
    fs = base.cfg.rates.control_hz
    N = max(int(round(m.duration * fs)) for m in machines)
    kv = np.asarray(kv_per_min, dtype=float)
    nk = kv.size
    X, V, kff, kp, ki, t_move, t_arr, x_from, x_to, n_cyc, k_dw = ([] for _ in range(11))
    for m, u in zip(machines, candidates):
        xs, vs = cycle_setpoints(m, N)
        t0, dur, xf, xt = m.cycle.moves()[0]
        X.append(np.repeat(xs[:, None], nk, axis=1))
        V.append(np.repeat(vs[:, None], nk, axis=1))
        kff += [u.k_FF] * nk
        kp += [m.params.controller.k_p] * nk
        ki += [m.params.controller.k_i] * nk
        t_move += [t0] * nk
        t_arr += [t0 + dur] * nk
        x_from += [xf] * nk
        x_to += [xt] * nk
        n_cyc += [int(round(m.duration * fs))] * nk
        k_dw += [int(round((t0 + dur + m.params.setpoint.dwell) * fs)) - 1] * nk
    run = run_closed_loop_many(base, np.tile(kv, len(candidates)), np.hstack(X), np.hstack(V), k_FF=kff,
                               k_p=kp, k_i=ki)
    xf_rows, xt_rows = np.array(x_from), np.array(x_to)
    tm = np.array(t_move) if readings.tau_from == "move_start" else np.zeros(len(t_move))
    tau_travel = run.response_time(tm, xf_rows, xt_rows)
    # "99 % of its end": the end-of-stroke coordinate counted from the start of the stroke
    stroke0 = base.params.limits.travel_min
    frac = (stroke0 + 0.99 * (xt_rows - stroke0) - xf_rows) / (xt_rows - xf_rows)
    tau_end = run.response_time(tm, xf_rows, xt_rows, frac)
    tau_move = run.response_time(np.array(t_move), xf_rows, xt_rows)
    err_arr = run.slide_error_at(np.array(t_arr), xt_rows)
    err_dw = run.slide_error(np.array(k_dw), xt_rows)
    e_el = run.motoring_energy(np.array(n_cyc), "electrical")
    e_me = run.motoring_energy(np.array(n_cyc), "mechanical")
    tau = {"travel": tau_travel, "end": tau_end}[readings.tau_target]
    err = {"arrival": err_arr, "dwell_end": err_dw}[readings.error]
    energy = {"electrical": e_el, "mechanical": e_me}[readings.energy]
    sat = np.array([run.saturated[:n, r].mean() for r, n in enumerate(n_cyc)])
    out = []
    for c, u in enumerate(candidates):
        sl = slice(c * nk, (c + 1) * nk)
        alt = {"tau_end_s": tau_end[sl], "tau_move_s": tau_move[sl], "energy_mechanical_kj": e_me[sl] * 1e-3,
               "error_dwell_end_um": err_dw[sl] * 1e6} if alternatives else {}
        out.append(Table1Model(u, tuple(kv.tolist()), tau[sl], err[sl] * 1e6, energy[sl] * 1e-3, sat[sl], alt))
    return out


def _paper(kv: Sequence[float]) -> dict[str, np.ndarray]:
    idx = [KV.index(float(k)) for k in kv]
    return {"tau_s": np.array([ROWS[i][2] for i in idx]), "energy_kj": np.array([ROWS[i][3] for i in idx]),
            "error_um": np.array([PAPER_SIGNED_ERROR_UM[i] for i in idx]),
            "cost": np.array([ROWS[i][4] for i in idx])}


def energy_scale(model: Table1Model, kv: Sequence[float] = FIT_KV) -> float:
    """s minimising Σ (s E_model - E_paper)² over the rows ``kv`` (closed form)."""
    sel = [model.kv_per_min.index(float(k)) for k in kv]
    Em, Ep = model.energy_kj[sel], _paper(kv)["energy_kj"]
    return float(Em @ Ep / (Em @ Em))


def residuals(model: Table1Model, kv: Sequence[float], scale: float) -> dict[str, np.ndarray]:
    """(model - paper) / column span per row of ``kv``: τ, signed error, s x energy."""
    sel = [model.kv_per_min.index(float(k)) for k in kv]
    p = _paper(kv)
    tau = np.nan_to_num(model.tau_s[sel], nan=10.0)
    return {"tau_s": (tau - p["tau_s"]) / SPANS["tau_s"],
            "error_um": (model.error_um[sel] - p["error_um"]) / SPANS["error_um"],
            "energy_kj": (scale * model.energy_kj[sel] - p["energy_kj"]) / SPANS["energy_kj"]}


def _stack(r: dict[str, np.ndarray]) -> np.ndarray:
    return np.concatenate([r["tau_s"], r["error_um"], r["energy_kj"]])


def cost_residuals(model: Table1Model, kv: Sequence[float]) -> np.ndarray:
    """(C_model - C_paper) / C's span in Table 1 per row of ``kv``; C of eq. (22) over the model's rows."""
    sel = [model.kv_per_min.index(float(k)) for k in kv]
    r: FloatArray = (model.cost()[sel] - _paper(kv)["cost"]) / SPANS["cost"]
    return r


def rms(r: dict[str, np.ndarray]) -> float:
    """RMS of the scaled residuals of all three columns [-] (1 = one column span)."""
    return float(np.sqrt(np.mean(_stack(r) ** 2)))


@dataclass(frozen=True)
class Table1Fit:
    """A fit of :class:`Unknowns` to Table 1."""

    unknowns: Unknowns
    model: Table1Model                 # all 19 rows
    energy_scale: float
    fit_residuals: dict[str, np.ndarray]
    validation_residuals: dict[str, np.ndarray]
    rms_fit: float
    rms_validation: float
    evaluations: int
    wall_time_s: float

    @property
    def optimal_kv_per_min(self) -> float:
        """The kv of the lowest C of eq. (22) over the model's 19 rows."""
        return float(self.model.kv_per_min[int(np.argmin(self.model.cost()))])


def fit_table1(cfg: RunConfig, start: Unknowns, *, readings: Readings = Readings(), max_nfev: int = 40,
               fd_step: float = 0.01, cost_weight: float = 2.0, log: Any = None) -> Table1Fit:
    """Least squares of the scaled residuals of the fit rows over :class:`Unknowns`.

    The objective stacks the three columns' residuals and C of eq. (22) as a fourth column
    (:func:`cost_residuals`, weighted by ``cost_weight``): C is the table's headline and the
    only column that sees the energy's rise, ener_min / ener, independently of the scale s.

    Trust-region reflective (scipy ``least_squares``) within :func:`_bounds`; the Jacobian by
    forward differences (``fd_step`` in the fit coordinates), its columns stepped in the same
    batch as the point itself. Every evaluation runs all 19 rows, so the validation
    residuals come with the fit.
    """
    t0 = time.perf_counter()
    base = servo_machine(cfg)
    lo, hi = _bounds(base, start.fitted())
    cache: dict[bytes, tuple[np.ndarray, np.ndarray, Table1Model]] = {}
    count = [0]

    def point(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, Table1Model]:
        key = np.asarray(z, dtype=float).tobytes()
        if key not in cache:
            zs = [np.array(z, dtype=float)]
            for i in range(len(z)):
                zi = np.array(z, dtype=float)
                step = fd_step if zi[i] + fd_step <= hi[i] else -fd_step
                zi[i] += step
                zs.append(zi)
            models = evaluate(cfg, [start.with_vector(v) for v in zs], KV, readings)
            count[0] += 1
            f = []
            for m in models:
                s = energy_scale(m)
                f.append(np.concatenate([_stack(residuals(m, FIT_KV, s)), cost_weight * cost_residuals(m, FIT_KV)]))
            J = np.column_stack([(fi - f[0]) / (zs[i + 1][i] - z[i]) for i, fi in enumerate(f[1:])])
            cache.clear()
            cache[key] = (f[0], J, models[0])
            if log is not None:
                log(f"  eval {count[0]:3d}: {start.with_vector(z).as_dict()} rms_fit {np.sqrt(np.mean(f[0] ** 2)):.4f}")
        return cache[key]

    z0 = np.clip(start.vector(), lo + 1e-9, hi - 1e-9)
    sol = scipy.optimize.least_squares(lambda z: point(z)[0], z0, jac=lambda z: point(z)[1],
                                       bounds=(lo, hi), max_nfev=max_nfev, x_scale="jac")
    return table1_fit_at(cfg, start.with_vector(sol.x), readings=readings, evaluations=count[0],
                         wall_time_s=time.perf_counter() - t0)


def table1_fit_at(cfg: RunConfig, u: Unknowns, *, readings: Readings = Readings(), evaluations: int = 1,
                  wall_time_s: float = 0.0) -> Table1Fit:
    """The residuals of both halves at the unknowns ``u`` (one evaluation of all 19 rows)."""
    model = evaluate(cfg, [u], KV, readings)[0]
    s = energy_scale(model)
    rf, rv = residuals(model, FIT_KV, s), residuals(model, VALIDATION_KV, s)
    return Table1Fit(u, model, s, rf, rv, rms(rf), rms(rv), evaluations, wall_time_s)


def unknowns_of(cfg: RunConfig) -> Unknowns:
    """The :class:`Unknowns` a parameter file holds (its first move and k_FF)."""
    m = servo_machine(cfg)
    _, _, x_from, x_to = m.cycle.moves()[0]
    sp, g = m.params.setpoint, m.params.controller
    return Unknowns(x_to - x_from, sp.v_max, sp.a_max, sp.j_max, g.k_FF, sp.initial_dwell, g.k_p)


#: where the identification starts, from Table 1's own columns (docs/servo_table1.md):
#: the error's zero crossing at ≈ 2690 1/min gives α = 1 - k_FF ≈ 0.08 (e ∝ j (α/kv³ -
#: (1 + α) T_v/kv²) at the setpoint's arrival, T_v ≈ 1.7 ms the shipped velocity loop's lag),
#: τ's spread the lag tail ln(L/kv)/kv with L = α v / (0.01 D) ≈ 100 1/s, the 758 µm at 625 1/min
#: a lag of ≈ 0.11 D there: D ≈ 7 mm; τ's level 1.32 s the standstill before the move; the
#: velocity loop the file's. The move is the trapezoid at the file's rapid traverse (feed and
#: jerk not fitted: the short move is acceleration-limited and the profile has no jerk limit)
START = Unknowns(travel=0.007, v_max=None, a_max=3.0, j_max=None, k_FF=0.92, initial_dwell=1.25, k_p=6.0)


def _trend(model: Table1Model, tau: np.ndarray | None = None, energy: np.ndarray | None = None,
           error: np.ndarray | None = None) -> dict[str, float]:
    """What "What it must show" asks of a sweep: τ drop, energy rise, zero crossing, optimum."""
    tau = model.tau_s if tau is None else tau
    energy = model.energy_kj if energy is None else energy
    error = model.error_um if error is None else error
    c = cost_function(np.abs(error), energy, tau)
    return {"tau_drop_pct": float(100.0 * (tau[0] - tau[-1]) / tau[0]),
            "energy_rise_pct": float(100.0 * (energy[-1] / energy[0] - 1.0)),
            "error_sign_changes": float(np.count_nonzero(np.diff(np.sign(error)) != 0)),
            "optimal_kv_per_min": float(model.kv_per_min[int(np.argmin(c))])}


def identify_table1(cfg: RunConfig, *, start: Unknowns = START, max_nfev: int = 40,
                    out: str | Path | None = None, log: Any = None) -> dict[str, Any]:
    """``feed-axis-sim identify servo-table1 CONFIG``: fit, report, write the parameter file.

    Returns the identify JSON: ``values`` (the fitted unknowns by parameter name, and the
    energy scale), ``residuals`` (each row of both halves: paper and model τ, signed error,
    scaled energy, C and the scaled residuals; the RMS of each half; the optimum; the trends
    under each reading), ``file`` (the parameter file written: ``servo_axis_table1.yaml``
    beside CONFIG unless ``out``).
    """
    fit = fit_table1(cfg, start, max_nfev=max_nfev, log=log)
    path = Path(out) if out is not None else Path(cfg.source.split(" + ")[0]).parent / "servo_axis_table1.yaml"
    write_table1_file(cfg, fit, path)
    return report_table1(cfg, fit, path)


def report_table1(cfg: RunConfig, fit: Table1Fit, path: str | Path | None = None) -> dict[str, Any]:
    """The identify JSON of a fit (see :func:`identify_table1`); ``path``: the file written."""
    m = evaluate(cfg, [fit.unknowns], KV, alternatives=True)[0]
    s = fit.energy_scale
    p = _paper(KV)
    c_model = m.cost()
    rows: list[dict[str, Any]] = []
    for i, kv in enumerate(KV):
        half = "fit" if kv in FIT_KV else "validation"
        r = residuals(m, [kv], s)
        rows.append({"target": f"kv {kv:.0f} ({half})", "tau_paper_s": float(p["tau_s"][i]),
                     "tau_model_s": float(m.tau_s[i]), "error_paper_um": float(p["error_um"][i]),
                     "error_model_um": float(m.error_um[i]), "energy_paper_kj": float(p["energy_kj"][i]),
                     "energy_model_kj": float(s * m.energy_kj[i]), "C_paper": float(p["cost"][i]),
                     "C_model": float(c_model[i]), "r_tau": float(r["tau_s"][0]),
                     "r_error": float(r["error_um"][0]), "r_energy": float(r["energy_kj"][0])})
    rows.append({"target": "RMS of the scaled residuals (fit rows)", "paper": 0.0, "model": fit.rms_fit})
    rows.append({"target": "RMS of the scaled residuals (validation rows)", "paper": 0.0,
                 "model": fit.rms_validation})
    rows.append({"target": "C within 0.1 of Table 1 [rows of 19]", "paper": 19.0,
                 "model": float(np.count_nonzero(np.abs(c_model - p["cost"]) <= 0.1))})
    paper_trend = {"tau_drop_pct": 100.0 * (1.548 - 1.319) / 1.548, "energy_rise_pct": 100.0 * (4.558 / 2.948 - 1),
                   "error_sign_changes": 1.0, "optimal_kv_per_min": 2725.0}
    alt = m.alternatives
    for reading, tr in (("studies' definitions", _trend(m)),
                        ("tau from the start of the move", _trend(m, tau=alt["tau_move_s"])),
                        ("tau to 99 % of the end coordinate", _trend(m, tau=alt["tau_end_s"])),
                        ("energy over T_M w1 > 0", _trend(m, energy=alt["energy_mechanical_kj"])),
                        ("error at the end of the dwell", _trend(m, error=alt["error_dwell_end_um"]))):
        for k, v in tr.items():
            rows.append({"target": f"{k} ({reading})", "paper": float(paper_trend[k]), "model": v})
    values = {"travel D (mid-stroke to the move's end) [m]": fit.unknowns.travel,
              "setpoint.waypoints[0]": float(cfg.sections["setpoint"]["start"]) + fit.unknowns.travel}
    values.update({Unknowns.PARAMETERS[n]: float(getattr(fit.unknowns, n)) for n in fit.unknowns.fitted()
                   if n != "travel"})
    fitted_cfg = table1_config(cfg, fit.unknowns)
    g = servo_machine(fitted_cfg).params.controller
    if fit.unknowns.k_i is None:
        values["controller.k_i (k_p / the file's integral time)"] = g.k_i
    values["energy scale s (paper kJ / model kJ)"] = s
    # the fitted loop is stable over the sweep (the paper's loop, command k over period k)
    mach = servo_machine(fitted_cfg)
    for kv in (KV[0], KV[-1]):
        rows.append({"target": f"spectral radius of the sampled loop at kv {kv:.0f} (< 1: stable)", "paper": 1.0,
                     "model": loop_spectral_radius(mach, 0, kv_per_min=kv)})
    if path is not None:
        rows.append({"target": "parameter file written", "path": str(path)})
    return {"values": values, "residuals": rows, "unknowns": fit.unknowns.as_dict(),
            "rms_fit": fit.rms_fit, "rms_validation": fit.rms_validation,
            "optimal_kv_per_min": fit.optimal_kv_per_min, "paper_optimal_kv_per_min": 2725.0,
            "evaluations": fit.evaluations, "wall_time_s": fit.wall_time_s,
            "file": None if path is None else str(path)}


_SOURCE = "identified against Table 1 (identify servo-table1)"


def write_table1_file(cfg: RunConfig, fit: Table1Fit, path: str | Path) -> Path:
    """The parameter file of the Table 1 reproduction: ``cfg``'s file with the identified
    reference cycle and k_FF, each marked as identified, every other value keeping the
    source its comment gives (catalogue or paper)."""
    import re
    base = Path(cfg.source.split(" + ")[0]).read_text()
    u = fit.unknowns
    start = float(cfg.sections["setpoint"]["start"])
    tr = _trend(fit.model)
    header = (
        "# feed_axis_sim: the ball-screw servo axis of seed paper 000 set up for the paper's kv sweep\n"
        "# (Section 7, Fig. 11, Table 1, eq. 22): config/servo_axis.yaml with the values the paper leaves\n"
        "# out - the reference cycle (Fig. 8a is not in the text), the feed-forward k_FF and the velocity-loop\n"
        "# gain k_p (neither is given) - IDENTIFIED against Table 1 by\n"
        "# `feed-axis-sim identify servo-table1 config/servo_axis.yaml`: fitted on every other row of Table 1,\n"
        "# validated on the rest (the misprinted kv = 2500 row left out of both). The plant is servo_axis.yaml's\n"
        "# (catalogue and paper values, k_S_A identified against f1 = 152 Hz); every other value keeps the\n"
        "# source its comment gives.\n"
        f"# RMS of the scaled residuals: fit {fit.rms_fit:.3f}, validation {fit.rms_validation:.3f} (1 = a column's span).\n"
        f"# On this file: tau drops {tr['tau_drop_pct']:.1f} % (paper 14.8), the energy rises {tr['energy_rise_pct']:.1f} %\n"
        f"# (paper 54.6), the error changes sign {tr['error_sign_changes']:.0f}x (paper once, at ~2690 1/min), C is\n"
        f"# lowest at {tr['optimal_kv_per_min']:.0f} 1/min (paper 2725): docs/servo_table1.md.\n"
        "# Run: feed-axis-sim study servo-kv-sweep config/servo_axis_table1.yaml\n")
    text = header + base[base.index("/**:"):]

    def sub(section: str, key: str, value: str, comment: str) -> None:
        nonlocal text
        i = text.index(f"\n    {section}:\n")
        j = text.index(f"\n      {key}:", i)
        k = text.index("\n", j + 1)
        text = text[:j] + "\n" + f"      {key}: {value}".ljust(26) + f"  # {comment}" + text[k:]

    sub("setpoint", "waypoints", f"[{start + u.travel:.6g}, {start:g}]",
        f"[m] mid-stroke + travel D = {1e3 * u.travel:.4g} mm, back to mid-stroke: {_SOURCE}")
    sub("setpoint", "profile", PROFILE, "rapid positioning, jerk-free (BRISK) acceleration: not fitted")
    if u.v_max is not None:
        sub("setpoint", "v_max", f"{u.v_max:.6g}", f"[m/s] feed ({60 * u.v_max:.3g} m/min): {_SOURCE}")
    else:
        sub("setpoint", "v_max", f"{float(cfg.sections['setpoint']['v_max']):g}",
            "[m/s] rapid traverse 30 m/min (servo_axis.yaml), not reached: the move is acceleration-limited")
    sub("setpoint", "a_max", f"{u.a_max:.6g}", f"[m/s^2] {_SOURCE}")
    if u.j_max is not None:
        sub("setpoint", "j_max", f"{u.j_max:.6g}", f"[m/s^3] {_SOURCE}")
    else:
        sub("setpoint", "j_max", f"{float(cfg.sections['setpoint']['j_max']):g}",
            "[m/s^3] servo_axis.yaml's, unused by the trapezoid profile")
    sub("controller", "k_FF", f"{u.k_FF:.6g}", f"[-] velocity feed-forward: {_SOURCE}")
    if u.initial_dwell is not None:
        sub("setpoint", "initial_dwell", f"{u.initial_dwell:.6g}",
            f"[s] standstill at mid-stroke before the move, counted in tau: {_SOURCE}")
    if u.k_p is not None:
        g = cfg.sections["controller"]
        T_i = float(g["k_p"]) / float(g["k_i"])
        sub("controller", "k_p", f"{u.k_p:.6g}", f"[V s/rad] velocity-loop P gain (not in the paper): {_SOURCE}")
        if u.k_i is None:
            sub("controller", "k_i", f"{u.k_p / T_i:.6g}",
                f"[V/rad] k_p / {1e3 * T_i:.3g} ms, the integral time of servo_axis.yaml (catalogue tuning, not fitted)")
    if u.k_i is not None:
        sub("controller", "k_i", f"{u.k_i:.6g}", f"[V/rad] velocity-loop I gain (not in the paper): {_SOURCE}")
    text = re.sub(r"      # Reference cycle \(the paper's Fig\. 8a is not in the text\).*?\n(      # .*\n)*",
                  "      # Reference cycle of Table 1 (Fig. 8a is not in the text): standstill at mid-stroke, then\n"
                  "      # mid-stroke -> mid-stroke + D -> back, rapid positioning moves (trapezoid, acceleration-limited);\n"
                  "      # the standstill, travel and acceleration identified, the dwell after each move as in\n"
                  "      # servo_axis.yaml (it draws no energy).\n",
                  text)
    out = Path(path)
    out.write_text(text)
    return out
