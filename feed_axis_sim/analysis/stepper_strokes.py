"""Micro-stroke study of the stepper stage (seed paper 001, Figs. 5, 6, 12) and the
identification of the values the paper leaves out (Table 3 is a copy of Table 2).

* :func:`simulate_stroke`: one pulse train through driver + refined plant (or the
  conventional model), sampled at 0.1 ms; :func:`simulate_strokes`: several strokes of the
  refined plant, one row each of the batch's compiled closed loop.
* :func:`stepper_strokes`: strokes 10, 20, 50, 100 µm at 200 Hz, both models; returns a
  frozen :class:`StrokeStudy` with ``rows`` (one dict per model and stroke) and the series.
* :func:`velocity_features`: v_max, v_min, peak/trough sets, mean velocity of a record.
* :func:`identify_unknowns`: least squares (scipy.optimize) of the nut damping and the
  nut Stribeck parameters against the published simulated velocity extrema.
* :func:`plot_stepper_strokes`: PNGs like the paper's Figs. 5, 6 and 12.

Pure functions: no ROS, no files except in the plotting function.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.optimize
import scipy.signal

from feed_axis_sim.control.stepper_driver import PulseTrain, StepperDriverParams, ideal_position
from feed_axis_sim.models.stepper_conventional import ConventionalStage
from feed_axis_sim.models.stepper_stage import (TABLE_POSITION, TABLE_VELOCITY, StepperStage, StepperStageParams)
from feed_axis_sim.params import load_parameter_file
from feed_axis_sim.sim.stepper_loop import StepperLoop
from feed_axis_sim.typing import FloatArray, IntArray

__all__ = [
    "PAPER_TARGETS", "StrokeSeries", "StrokeStudy", "IdentificationResult",
    "simulate_stroke", "simulate_strokes", "velocity_features", "peak_trough_sets", "stepper_strokes", "identify_unknowns",
    "plot_stepper_strokes", "load_stepper_config", "IDENTIFIED_START", "IDENTIFIED_BOUNDS",
]

#: published simulated velocity extrema [mm/s], seed paper 001 sec. 4 (Figs. 5, 6, 10, 11)
PAPER_TARGETS: Mapping[str, float] = {
    "v_max_10": 1.69, "v_min_10": -0.7,      # 10 µm stroke (measured 1.79 / -0.8)
    "v_max_20": 1.77, "v_min_20": -0.3,      # 20 µm stroke (measured 1.77 / -0.4)
    "v_mean_100": 1.0,                       # 100 µm converges to 1 mm/s, 5 peaks / 4 troughs
}

#: the identified unknowns and their start values ("group.field" of StepperStageParams;
#: "nut_friction.f_sn_ratio" = f_sn / f_cn may be added). Start: a miniature rolling guide
#: with μ ≈ 0.008 under 0.2 kg (f_cn ≈ 0.015 N) and ζ ≈ 0.08 on the contact spring.
#: The ratio f_sn / f_cn (1.5) and v_sn (0.1 mm/s) are chosen: with them free the fit
#: improves by < 0.01 mm/s and drifts to the bounds (the extrema do not determine them).
IDENTIFIED_START: Mapping[str, float] = {"nut.b_n": 9.0, "nut_friction.f_cn": 0.015}
IDENTIFIED_BOUNDS: Mapping[str, tuple[float, float]] = {
    "nut.b_n": (0.0, 100.0), "nut_friction.f_cn": (0.0, 0.07),
    "nut_friction.f_sn_ratio": (1.0, 2.0), "nut_friction.v_sn": (2.0e-5, 2.0e-3),
}


@dataclass(frozen=True)
class StrokeSeries:
    """Time series of one run, sampled at dt. Arrays of shape (n,), SI."""

    model: str                 # "refined" | "conventional"
    stroke_um: float
    t: FloatArray              # [s]
    x: FloatArray              # [m] table position (from its start)
    v: FloatArray              # [m/s] table velocity
    x_ideal: FloatArray        # [m] ideal position of the pulses issued so far
    train: PulseTrain


@dataclass(frozen=True)
class StrokeStudy:
    """Result of :func:`stepper_strokes`."""

    rows: tuple[dict[str, Any], ...]
    series: tuple[StrokeSeries, ...]
    frequency: float
    dt: float

    def get(self, model: str, stroke_um: float) -> StrokeSeries:
        """The record of ``model`` ("refined", "conventional") at ``stroke_um`` [µm]; KeyError if none."""
        for s in self.series:
            if s.model == model and abs(s.stroke_um - stroke_um) < 1e-9:
                return s
        raise KeyError((model, stroke_um))

    def row(self, model: str, stroke_um: float) -> dict[str, Any]:
        """The table row (:func:`velocity_features`) of ``model`` at ``stroke_um`` [µm]; KeyError if none."""
        for r in self.rows:
            if r["model"] == model and abs(r["stroke_um"] - stroke_um) < 1e-9:
                return r
        raise KeyError((model, stroke_um))


def load_stepper_config(path: str | Path = "config/stepper_stage.yaml"
                        ) -> tuple[StepperStageParams, StepperDriverParams]:
    """Plant and driver parameters from the ROS 2 parameter file."""
    ros = load_parameter_file(path)
    return (StepperStageParams.from_mapping(ros.get("plant", {})),
            StepperDriverParams.from_mapping(ros.get("driver", {})))


# --- simulation -----------------------------------------------------------------------------

def simulate_stroke(stroke_um: float, params: StepperStageParams | None = None,
                    driver: StepperDriverParams | None = None, *, frequency: float = 200.0,
                    dt: float = 1e-4, settle: float = 0.08, model: str = "refined",
                    direction: int = 1) -> StrokeSeries:
    """Run one stroke: round(stroke / step) pulses at ``frequency``, the first at t = 0.

    Parameters
    ----------
    stroke_um : float
        Commanded stroke [µm] (a multiple of the step length, 5 µm / microsteps).
    params, driver : parameter objects (defaults: the dataclass defaults = the config file)
    frequency : float
        Pulse frequency [Hz].
    dt : float
        Sampling (and ZOH) period [s], 0.1 ms as the paper's measurement.
    settle : float
        Simulated time after the last pulse [s].
    model : "refined" or "conventional"
        The refined plant runs in the batch's compiled closed loop
        (:class:`~feed_axis_sim.sim.stepper_loop.StepperLoop`, :func:`simulate_strokes`).
    """
    if model == "refined":
        return simulate_strokes([stroke_um], params, driver, frequency=frequency, dt=dt, settle=settle,
                                direction=direction)[0]
    if model != "conventional":
        raise ValueError(f"model must be 'refined' or 'conventional', got {model!r}")
    params = params if params is not None else StepperStageParams()
    driver = driver if driver is not None else StepperDriverParams()
    train, t, counts = _pulses(stroke_um, params, driver, frequency, dt, settle, direction)
    n = t.size
    xs, vs = np.empty(n), np.empty(n)
    plant_c = ConventionalStage(params)
    x = plant_c.initial_state()
    stroke = direction * train.count * (params.step_length / driver.microsteps)
    for k in range(n):
        xs[k], vs[k] = x[0], x[1]
        T = plant_c.open_loop_torque(t[k], stroke, train.duration)
        x = plant_c.step(x, np.array([T]), dt)
    return StrokeSeries(model, float(stroke_um), t, xs, vs, _ideal(counts, params, driver), train)


def simulate_strokes(strokes_um: Sequence[float], params: StepperStageParams | None = None,
                     driver: StepperDriverParams | None = None, *, frequency: float = 200.0,
                     dt: float = 1e-4, settle: float | Sequence[float] = 0.08,
                     direction: int = 1) -> list[StrokeSeries]:
    """The refined plant's strokes (:func:`simulate_stroke`), one row each of the batch's
    compiled closed loop (driver, plant at the sampling period): a row that ends earlier runs
    on with its last pulse count and is cut to its own length. ``settle`` [s]: one for all
    strokes, or one per stroke."""
    params = params if params is not None else StepperStageParams()
    driver = driver if driver is not None else StepperDriverParams()
    settles = [float(settle)] * len(strokes_um) if isinstance(settle, (int, float)) else list(settle)
    runs = [_pulses(S, params, driver, frequency, dt, z, direction) for S, z in zip(strokes_um, settles)]
    N = max(t.size for _, t, _ in runs)
    counts = np.empty((N, len(runs)), dtype=np.int64)
    for r, (_, t, c) in enumerate(runs):
        counts[:, r] = c[-1]
        counts[:t.size, r] = c
    plant = StepperStage(params, driver.excitation)
    res = StepperLoop(plant, driver, 1, dt, rows=len(runs)).run(counts, None, N)
    res.raise_error()
    assert res.x is not None
    out = []
    for r, (S, (train, t, c)) in enumerate(zip(strokes_um, runs)):
        x = res.x[:t.size, :, r]
        out.append(StrokeSeries("refined", float(S), t, x[:, TABLE_POSITION] - x[0, TABLE_POSITION],
                                x[:, TABLE_VELOCITY].copy(), _ideal(c, params, driver), train))
    return out


def _pulses(stroke_um: float, params: StepperStageParams, driver: StepperDriverParams, frequency: float,
            dt: float, settle: float, direction: int) -> tuple[PulseTrain, FloatArray, IntArray]:
    """The pulse train of a stroke, the sampling times [s] and the pulse count at each."""
    step = params.step_length / driver.microsteps
    train = PulseTrain(frequency, int(round(stroke_um * 1e-6 / step)), direction)
    t = np.arange(int(round((train.t_last + settle) / dt)) + 1, dtype=float) * dt
    return train, t, train.counts_at(t)


def _ideal(counts: IntArray, params: StepperStageParams, driver: StepperDriverParams) -> FloatArray:
    return np.asarray(ideal_position(counts, params.screw.lead, params.motor.full_steps_per_rev,
                                     driver.microsteps), float)


def peak_trough_sets(s: StrokeSeries, prominence: float = 0.05e-3
                     ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The paper's *sets* of local peaks and troughs (Fig. 6 b) while the stage moves.

    The velocity is smoothed by a centred moving average over one pulse period (which
    merges the per-step ripple of one set); its maxima/minima of prominence >=
    ``prominence`` [m/s] from the first pulse to the first velocity reversal after the last
    pulse count, troughs only between the first and the last peak.

    Returns
    -------
    peak_times, trough_times : ndarray [s], ascending
    v_smooth : ndarray, shape of ``s.v`` [m/s]
    """
    t, v, tr = s.t, s.v, s.train
    dt = float(t[1] - t[0])
    w = max(1, int(round(1.0 / (tr.frequency * dt))))
    vs = np.convolve(v, np.ones(w) / w, mode="same")
    after = np.nonzero((t > tr.t_last) & (v < 0.0))[0]
    k_end = int(after[0]) if after.size else len(t) - 1
    seg = vs[: k_end + 1]
    pk, _ = scipy.signal.find_peaks(seg, prominence=prominence)
    tr_idx, _ = scipy.signal.find_peaks(-seg, prominence=prominence)
    tr_idx = tr_idx[(tr_idx > pk[0]) & (tr_idx < pk[-1])] if pk.size else tr_idx[:0]
    return t[pk], t[tr_idx], vs


def velocity_features(s: StrokeSeries, prominence: float = 0.05e-3) -> dict[str, Any]:
    """Features of one record (velocities in mm/s).

    * ``v_max_mm_s``, ``v_min_mm_s``: extrema of the whole record.
    * ``peaks``, ``troughs``: number of peak/trough sets, :func:`peak_trough_sets`.
    * ``v_mean_mm_s``: mean velocity over the second half of the pulse train,
      (x(t_b) - x(t_a)) / (t_b - t_a), t_a = D/2, t_b = D, D = count / frequency.
    """
    t, v, x, tr = s.t, s.v, s.x, s.train
    dt = float(t[1] - t[0])
    pk, trough, _ = peak_trough_sets(s, prominence)
    D = tr.duration
    ka, kb = int(round(0.5 * D / dt)), int(round(D / dt))
    v_mean = (x[kb] - x[ka]) / ((kb - ka) * dt) if kb > ka else float("nan")
    return {
        "v_max_mm_s": float(v.max() * 1e3),
        "v_min_mm_s": float(v.min() * 1e3),
        "peaks": int(pk.size),
        "troughs": int(trough.size),
        "v_mean_mm_s": float(v_mean * 1e3),
    }


def stepper_strokes(params: StepperStageParams | None = None,
                    driver: StepperDriverParams | None = None, *,
                    strokes_um: Sequence[float] = (10.0, 20.0, 50.0, 100.0),
                    frequency: float = 200.0, dt: float = 1e-4, settle: float = 0.08,
                    models: Sequence[str] = ("refined", "conventional")) -> StrokeStudy:
    """The study of paper Figs. 5, 6 (refined) and 12 (conventional).

    Returns
    -------
    StrokeStudy
        ``rows``: dicts ``{model, stroke_um, v_max_mm_s, v_min_mm_s, peaks, troughs,
        v_mean_mm_s}``, one per model and stroke; ``series``: the time series.
    """
    rows, series = [], []
    for model in models:
        runs = (simulate_strokes(strokes_um, params, driver, frequency=frequency, dt=dt, settle=settle)
                if model == "refined" else
                [simulate_stroke(S, params, driver, frequency=frequency, dt=dt, settle=settle, model=model)
                 for S in strokes_um])
        for S, s in zip(strokes_um, runs):
            series.append(s)
            rows.append({"model": model, "stroke_um": float(S), **velocity_features(s)})
    return StrokeStudy(tuple(rows), tuple(series), frequency, dt)


# --- identification -----------------------------------------------------------------------

@dataclass(frozen=True)
class IdentificationResult:
    """What :func:`identify_unknowns` found: the parameters, the fit against the targets."""

    params: StepperStageParams
    values: dict[str, float]         # "group.field" -> identified value (SI)
    achieved: dict[str, float]       # target name -> model value [mm/s]
    targets: dict[str, float]
    cost: float
    nfev: int
    success: bool


def _with_values(params: StepperStageParams, values: Mapping[str, float]) -> StepperStageParams:
    """params with ``{"group.field": value}`` set. ``nut_friction.f_sn_ratio`` sets
    f_sn = ratio * f_cn; without it a new f_cn keeps the ratio f_sn / f_cn of ``params``."""
    groups: dict[str, dict[str, float]] = {}
    ratio = None
    for name, v in values.items():
        g, f = name.split(".")
        if f == "f_sn_ratio":
            ratio = float(v)
            continue
        groups.setdefault(g, {})[f] = float(v)
    nf = params.nut_friction
    if ratio is None and "f_cn" in groups.get("nut_friction", {}) and nf.f_cn > 0.0:
        ratio = nf.f_sn / nf.f_cn
    if ratio is not None:
        f_cn = groups.get("nut_friction", {}).get("f_cn", nf.f_cn)
        groups.setdefault("nut_friction", {})["f_sn"] = ratio * f_cn
    return params.replace(**groups)


def _achieved(params: StepperStageParams, driver: StepperDriverParams | None,
              frequency: float, dt: float, with_mean: bool = True) -> dict[str, float]:
    out: dict[str, float] = {}
    strokes, settles = [10.0, 20.0] + ([100.0] if with_mean else []), [0.06, 0.06, 0.01]
    runs = simulate_strokes(strokes, params, driver, frequency=frequency, dt=dt, settle=settles[:len(strokes)])
    for S, s in zip(strokes[:2], runs):
        f = velocity_features(s)
        out[f"v_max_{int(S)}"] = f["v_max_mm_s"]
        out[f"v_min_{int(S)}"] = f["v_min_mm_s"]
    if with_mean:
        out["v_mean_100"] = velocity_features(runs[2])["v_mean_mm_s"]
    return out


def identify_unknowns(params: StepperStageParams | None = None,
                      driver: StepperDriverParams | None = None, *,
                      start: Mapping[str, float] | None = None,
                      bounds: Mapping[str, tuple[float, float]] | None = None,
                      targets: Mapping[str, float] = PAPER_TARGETS,
                      frequency: float = 200.0, dt: float = 1e-4,
                      max_nfev: int = 100) -> IdentificationResult:
    """Identify the unknown values against the published velocity extrema (rerunnable).

    Least squares (scipy.optimize.least_squares, trust-region reflective, bounded) of the
    residuals model - paper [mm/s] for the 10/20 µm extrema and the 100 µm mean velocity
    (:data:`PAPER_TARGETS`).

    Parameters
    ----------
    params, driver : the starting parameter set (default: dataclass defaults)
    start : {"group.field": value}
        The unknowns and their start values; default :data:`IDENTIFIED_START`: nut damping
        b_n, nut Coulomb friction f_cn, static/Coulomb ratio f_sn/f_cn (bounded to [1, 2]
        so the curve stays a Stribeck curve) and the Stribeck speed v_sn. The screw
        friction barely reaches the table (the detent stiffness, 1.9e8 N/m at the table,
        absorbs it) and the lead error changes the transmission by 2πC/T < 1 %: both are
        chosen, not identified.
    bounds : {"group.field": (lo, hi)}, default :data:`IDENTIFIED_BOUNDS`

    Returns
    -------
    IdentificationResult (``params`` is the input with the identified values set)
    """
    params = params if params is not None else StepperStageParams()
    start = dict(start if start is not None else IDENTIFIED_START)
    bnd = dict(IDENTIFIED_BOUNDS)
    bnd.update(bounds or {})
    names = list(start)
    x0 = np.array([start[k] for k in names], float)
    scale = np.where(x0 != 0.0, np.abs(x0), 1.0)
    lo = np.array([bnd.get(k, (0.0, np.inf))[0] for k in names]) / scale
    hi = np.array([bnd.get(k, (0.0, np.inf))[1] for k in names]) / scale
    keys = list(targets)
    with_mean = "v_mean_100" in targets

    def residual(z: FloatArray) -> FloatArray:
        p = _with_values(params, dict(zip(names, z * scale)))
        a = _achieved(p, driver, frequency, dt, with_mean)
        return np.array([a[k] - targets[k] for k in keys])

    sol = scipy.optimize.least_squares(residual, np.clip(x0 / scale, lo, hi), bounds=(lo, hi),
                                       diff_step=1e-3, max_nfev=max_nfev)
    values = {k: float(v) for k, v in zip(names, sol.x * scale)}
    p_id = _with_values(params, values)
    achieved = _achieved(p_id, driver, frequency, dt, with_mean)
    return IdentificationResult(params=p_id, values=values, achieved=achieved,
                                targets=dict(targets), cost=float(sol.cost),
                                nfev=int(sol.nfev), success=bool(sol.success))


# --- plots --------------------------------------------------------------------------------

def plot_stepper_strokes(study: StrokeStudy, out_dir: str | Path) -> list[Path]:
    """Write velocity-time PNGs like the paper's figures; returns the paths.

    ``fig5_refined_10_20um.png`` (Fig. 5), ``fig6_refined_50_100um.png`` (Fig. 6),
    ``fig12_conventional.png`` (Fig. 12, all strokes in one axes).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.axes import Axes

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []

    def panel(ax: Axes, s: StrokeSeries) -> None:
        ax.plot(s.t * 1e3, s.v * 1e3, lw=1.0)
        ax.axhline(0.0, color="0.6", lw=0.6)
        r = study.row(s.model, s.stroke_um)
        ax.set_title(f"{s.stroke_um:g} µm stroke: v_max {r['v_max_mm_s']:.2f}, "
                     f"v_min {r['v_min_mm_s']:.2f} mm/s", fontsize=9)
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("velocity [mm/s]")
        ax.grid(True, lw=0.3)

    for name, strokes, label in (("fig5_refined_10_20um.png", (10.0, 20.0), "Fig. 5"),
                                 ("fig6_refined_50_100um.png", (50.0, 100.0), "Fig. 6")):
        have = [S for S in strokes if any(s.model == "refined" and s.stroke_um == S
                                          for s in study.series)]
        if not have:
            continue
        fig, axes = plt.subplots(1, len(have), figsize=(5.5 * len(have), 3.8), squeeze=False)
        for ax, S in zip(axes[0], have):
            panel(ax, study.get("refined", S))
        fig.suptitle(f"Refined model, {study.frequency:g} Hz pulses ({label} of the paper)",
                     fontsize=10)
        fig.tight_layout()
        p = out / name
        fig.savefig(p, dpi=120)
        plt.close(fig)
        paths.append(p)

    conv = [s for s in study.series if s.model == "conventional"]
    if conv:
        fig, ax = plt.subplots(figsize=(6.5, 4.0))
        for s in conv:
            ax.plot(s.t * 1e3, s.v * 1e3, lw=1.0, label=f"{s.stroke_um:g} µm")
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("velocity [mm/s]")
        ax.set_title("Conventional second-order model (Fig. 12 of the paper)", fontsize=10)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        p = out / "fig12_conventional.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        paths.append(p)
    return paths
