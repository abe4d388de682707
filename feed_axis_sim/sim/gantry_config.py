"""The gantry's sections of its parameter file: the plant and the drives with their controllers.

The plant's drive parameters are the model's (:mod:`feed_axis_sim.models.gantry_params`); the
cascade gains of each drive's controller are added here, where plant and controller meet.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from feed_axis_sim.control.cascade import CascadeGains
from feed_axis_sim.models.gantry_params import AxisDriveParams, GantryDrives, GantryParams
from feed_axis_sim.params import build, spec

__all__ = ["GantryAxisDrive", "GantryDriveSection", "GantryConfig"]


@dataclass(frozen=True, kw_only=True)
class GantryAxisDrive(AxisDriveParams):
    """One axis's drive (``drives.x``): the plant's drive parameters and its cascade's gains."""

    controller: CascadeGains = spec(doc="cascade P/PI gains (feed_axis_sim.control.cascade)")


@dataclass(frozen=True, kw_only=True)
class GantryDriveSection(GantryDrives):
    """The ``drives.*`` section: the three drives with their controllers' gains."""

    x: GantryAxisDrive = spec()
    y: GantryAxisDrive = spec()
    z: GantryAxisDrive = spec()

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], prefix: str = "drives.") -> "GantryDriveSection":
        """The three drives from the nested parameter mapping under ``prefix``, validated."""
        out: GantryDriveSection = build(cls, mapping, prefix)
        return out


@dataclass(frozen=True, kw_only=True)
class GantryConfig:
    """The gantry's own sections of config/gantry.yaml (machine, plant, drives)."""

    machine: str = spec("gantry", choices=("gantry",))
    plant: GantryParams = spec(GantryParams())
    drives: GantryDriveSection = spec()

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "GantryConfig":
        """The gantry's own sections of a parameter file (the run sections are the schedule's)."""
        out: GantryConfig = build(cls, {k: v for k, v in mapping.items() if k in ("machine", "plant", "drives")}, "")
        return out
