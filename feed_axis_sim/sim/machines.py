"""The registry of machines: each builds, from one validated parameter file, the four stages
of the schedule (what a machine is: :mod:`.machine`).

A node builds only the stage it runs; the batch schedule builds all four. Both call the same
objects with the same numbers, which is why a lockstep run equals the batch run. This module
is the registry; each machine and its own stages live in their module (:mod:`.servo_axis`,
:mod:`.stepper_stage`, :mod:`.gantry`), the stages they share in :mod:`.stages`.
"""
from __future__ import annotations

from typing import Any

from feed_axis_sim.params import RUN_KEYS, ParameterError, RunConfig, SchemaEntry, suggest, run_schema
from feed_axis_sim.sim.gantry import GantryMachine
from feed_axis_sim.sim.machine import Machine
from feed_axis_sim.basics.records import TOPIC_TYPES
from feed_axis_sim.sim.servo_axis import ServoAxisMachine
from feed_axis_sim.sim.stepper_stage import StepperStageMachine

__all__ = ["MACHINE_CLASSES", "build_machine", "machine_schema", "topic_types"]


MACHINE_CLASSES: dict[str, Any] = {"servo_axis": ServoAxisMachine, "stepper_stage": StepperStageMachine,
                                   "gantry": GantryMachine}


def check_sections(cfg: RunConfig, allowed: tuple[str, ...]) -> None:
    """Refuse a section of the parameter file that is neither the run's nor one of ``allowed``."""
    for key in cfg.sections:
        if key not in RUN_KEYS and key not in allowed:
            raise ParameterError(key, f"unknown section for machine {cfg.machine}"
                                 + suggest(key, RUN_KEYS + allowed))


def topic_types(machine: Machine) -> dict[str, tuple[str, type]]:
    """Relative topic name -> (message type, record class) of a machine's streams."""
    return {**TOPIC_TYPES, "setpoint": machine.setpoint_type}


def machine_schema(machine: Any) -> dict[str, SchemaEntry]:
    """Every parameter a file of ``machine`` may hold, by dotted name (the run's own alone for
    an unknown machine, which :func:`build_machine` refuses)."""
    cls = MACHINE_CLASSES.get(machine) if isinstance(machine, str) else None
    return run_schema(cls.parameter_classes() if cls else {})


def build_machine(cfg: RunConfig) -> Machine:
    """The machine ``cfg.machine`` built from the run's parameters, its sections checked first."""
    try:
        cls = MACHINE_CLASSES[cfg.machine]
    except KeyError:
        raise ParameterError("machine", f"machine '{cfg.machine}' is not available yet") from None
    check_sections(cfg, tuple(cls.parameter_classes()))
    machine: Machine = cls(cfg)
    return machine
