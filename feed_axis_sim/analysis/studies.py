"""The registry behind ``feed-axis-sim study NAME`` and ``feed-axis-sim identify NAME``.

Each study takes the validated run configuration (``--set`` already applied) and an optional
plot directory, and returns a JSON-able dict; the computing lives in the machine's study
module, this file only dispatches and formats.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from feed_axis_sim.params import ParameterError, RunConfig

if TYPE_CHECKING:
    from feed_axis_sim.control.stepper_driver import StepperDriverParams
    from feed_axis_sim.models.gantry_params import GantryParams
    from feed_axis_sim.models.stepper_stage import StepperStageParams

__all__ = ["run", "identify", "print_table", "format_identification", "study_names"]

Study = Callable[[RunConfig, "str | None"], dict[str, Any]]
"""A study: (run configuration, plot directory or None) -> its JSON-able result."""


def _need(cfg: RunConfig, machine: str, name: str) -> None:
    if cfg.machine != machine:
        raise ParameterError("machine", f"study '{name}' is for a {machine} file, this one is {cfg.machine}")


def _stepper_params(cfg: RunConfig) -> tuple[StepperStageParams, StepperDriverParams]:
    from feed_axis_sim.control.stepper_driver import StepperDriverParams
    from feed_axis_sim.models.stepper_stage import StepperStageParams
    s = cfg.sections
    return (StepperStageParams.from_mapping(s.get("plant", {})),
            StepperDriverParams.from_mapping(s.get("driver", {})))


def _stepper_strokes(cfg: RunConfig, plot_dir: str | None) -> dict[str, Any]:
    from feed_axis_sim.analysis.stepper_strokes import plot_stepper_strokes, stepper_strokes
    _need(cfg, "stepper_stage", "stepper-strokes")
    study = stepper_strokes(*_stepper_params(cfg))
    out: dict[str, Any] = {"rows": [dict(r) for r in study.rows]}
    if plot_dir:
        out["plots"] = [str(p) for p in plot_stepper_strokes(study, plot_dir)]
    return out


def _plot(fn: Callable[[Any, str], object], result: Any, plot_dir: str, name: str) -> str:
    Path(plot_dir).mkdir(parents=True, exist_ok=True)
    path = str(Path(plot_dir) / name)
    fn(result, path)
    return path


def _gantry_params(cfg: RunConfig) -> GantryParams:
    from feed_axis_sim.sim.gantry_config import GantryConfig
    plant: GantryParams = GantryConfig.from_mapping(cfg.sections).plant
    return plant


def _gantry_modes(cfg: RunConfig, plot_dir: str | None) -> dict[str, Any]:
    from feed_axis_sim.analysis.gantry_modes import gantry_modes
    from feed_axis_sim.analysis.gantry_plots import plot_modes
    _need(cfg, "gantry", "gantry-modes")
    res = gantry_modes(_gantry_params(cfg))
    out: dict[str, Any] = {"rows": [{"x_mm": r.x_mm, "y_mm": r.y_mm, "z_mm": r.z_mm,
                                     "frequencies_hz": list(r.frequencies_hz)} for r in res.rows],
                           "table2": [dict(t) for t in res.table2]}
    if plot_dir:
        out["plots"] = [_plot(plot_modes, res, plot_dir, "gantry_modes.png")]
    return out


def _gantry_coupling(cfg: RunConfig, plot_dir: str | None) -> dict[str, Any]:
    from feed_axis_sim.analysis.gantry_coupling import gantry_coupling
    from feed_axis_sim.analysis.gantry_plots import plot_coupling
    _need(cfg, "gantry", "gantry-coupling")
    res = gantry_coupling(_gantry_params(cfg))
    out: dict[str, Any] = {"rows": [{"moving": r.moving, "dev_um": dict(r.dev_um)} for r in res.rows]}
    if plot_dir:
        out["plots"] = [_plot(plot_coupling, res, plot_dir, "gantry_coupling.png")]
    return out


def _identify_gantry_study(cfg: RunConfig, plot_dir: str | None) -> dict[str, Any]:
    return identify("gantry", cfg)


def _studies() -> dict[str, Study]:
    from feed_axis_sim.analysis.servo_studies import STUDIES as SERVO
    return {**SERVO, "stepper-strokes": _stepper_strokes, "gantry-modes": _gantry_modes,
            "gantry-coupling": _gantry_coupling, "identify-gantry": _identify_gantry_study}


def study_names() -> list[str]:
    """The names ``feed-axis-sim study`` accepts, sorted."""
    return sorted(_studies())


def run(name: str, cfg: RunConfig, plot_dir: str | None = None) -> dict[str, Any]:
    """Run the study ``name`` on ``cfg`` (plots into ``plot_dir`` when given); its JSON-able result.

    Raises
    ------
    ParameterError
        An unknown study (with the nearest name), or a study for another machine.
    """
    studies = _studies()
    if name not in studies:
        import difflib
        near = difflib.get_close_matches(name, studies, n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        raise ParameterError("", f"unknown study '{name}'{hint}; studies: {', '.join(sorted(studies))}")
    return studies[name](cfg, plot_dir)


def identify(name: str, cfg: RunConfig) -> dict[str, Any]:
    """Identify what a paper leaves out against its published result.

    Returns
    -------
    dict
        ``values`` (dotted parameter name -> identified value, SI), ``residuals`` (one dict per
        target: the paper's and the model's value), and what the identification adds.
    """
    if name in ("servo-axis", "servo_axis"):
        from feed_axis_sim.analysis.servo_modal import F1_PAPER_HZ, identify_support_stiffness
        from feed_axis_sim.sim.machines import build_machine
        from feed_axis_sim.sim.servo_axis import ServoAxisMachine
        _need(cfg, "servo_axis", name)
        machine = build_machine(cfg)
        assert isinstance(machine, ServoAxisMachine)     # _need checked the machine
        k, f1 = identify_support_stiffness(machine.params.plant)
        return {"values": {"plant.screw.k_S_A": k},
                "residuals": [{"target": "first natural frequency at mid-stroke [Hz]",
                               "paper": F1_PAPER_HZ, "model": f1}]}
    if name in ("servo-table1", "servo_table1"):
        from feed_axis_sim.analysis.servo_table1 import identify_table1
        _need(cfg, "servo_axis", name)
        return identify_table1(cfg)
    if name in ("stepper-stage", "stepper_stage"):
        from feed_axis_sim.analysis.stepper_strokes import identify_unknowns
        _need(cfg, "stepper_stage", name)
        r = identify_unknowns(*_stepper_params(cfg))
        return {"values": dict(r.values),
                "residuals": [{"target": k, "paper": r.targets[k], "model": r.achieved[k]}
                              for k in r.targets]}
    if name in ("gantry", "identify-gantry"):
        from feed_axis_sim.analysis.gantry_identify import identify_gantry
        _need(cfg, "gantry", name)
        fit = identify_gantry(_gantry_params(cfg))
        return {"values": dict(fit.values), "residuals": [dict(x) for x in fit.residuals],
                "max_abs_residual_pct": fit.max_abs_residual_pct, "coupling_estimate_um": dict(fit.coupling),
                "table2_cost": fit.table2_cost, "coupling_cost": fit.coupling_cost, "objective": fit.objective}
    raise ParameterError("", f"unknown identification '{name}': servo-axis, servo-table1, stepper-stage, gantry")


def format_identification(name: str, result: dict[str, Any]) -> str:
    """The plain-text view of an :func:`identify` result."""
    lines = [f"identified ({name}):"]
    if name in ("gantry", "identify-gantry"):
        from feed_axis_sim.analysis.gantry_identify import format_identify_rows
        return "\n".join(lines + [format_identify_rows(result["values"], result["residuals"],
                                                        result.get("coupling_estimate_um", {}))])
    lines += [f"  {k:36s} {v:.6g}" for k, v in result["values"].items()]
    lines.append("residuals:")
    for r in result["residuals"]:
        lines.append("  " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                      for k, v in r.items()))
    return "\n".join(lines)


def print_table(name: str, result: dict[str, Any]) -> None:
    """A plain-text view of a study's JSON (rows as a table, the rest as key: value)."""
    rows = result.get("rows")
    if rows:
        keys = list(rows[0])
        print("  ".join(f"{k:>14s}" for k in keys))
        for r in rows:
            print("  ".join(f"{_fmt(r[k]):>14s}" for k in keys))
    for k, v in result.items():
        if k != "rows" and not isinstance(v, (list, dict)) or k in ("modal_deformation",):
            print(f"{k}: {json.dumps(v) if isinstance(v, dict) else _fmt(v)}")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.5g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}={_fmt(x)}" for k, x in v.items())
    return str(v)
