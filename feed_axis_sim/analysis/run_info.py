"""The run description an analysis needs besides the messages: machine, clock mode, rates,
parameters, from a bag's custom_data or from the configuration of a batch run."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from feed_axis_sim.bag.reader import bag_custom_data

__all__ = ["RunInfo", "bag_run_info", "config_run_info"]


@dataclass
class RunInfo:
    """What the analysis needs to know about a run besides its messages."""

    machine: str = ""
    clock_mode: str = ""
    rates: dict[str, Any] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)
    custom_data: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_custom_data(cls, data: Mapping[str, str]) -> "RunInfo":
        """From a bag's custom_data: the ``feed_axis_sim.*`` keys, rates and parameters parsed from YAML."""
        from feed_axis_sim.params import load_yaml
        data = dict(data)
        return cls(machine=data.get("feed_axis_sim.machine", ""),
                   clock_mode=data.get("feed_axis_sim.clock_mode", ""),
                   rates=dict(load_yaml(data.get("feed_axis_sim.rates", "{}")) or {}),
                   parameters=dict(load_yaml(data.get("feed_axis_sim.parameters", "{}")) or {}),
                   custom_data=data)

    def rate(self, name: str) -> float | None:
        """The rate ``name`` (e.g. ``control_hz``) [Hz], or None when it is absent or 0."""
        v = self.rates.get(name)
        return float(v) if v else None

    def param(self, dotted: str, default: Any = None) -> Any:
        """The parameter at the dotted name (``monitor.tolerance``), or ``default`` when absent."""
        node: Any = self.parameters
        for part in dotted.split("."):
            if not isinstance(node, Mapping) or part not in node:
                return default
            node = node[part]
        return node



def bag_run_info(path: str | Path) -> RunInfo:
    """The run description of a bag (folder or .mcap): metadata.yaml's custom_data, else the
    custom_data.yaml a killed writer leaves, else an empty one.

    Raises
    ------
    BagError
        A description file that is not YAML.
    """
    return RunInfo.from_custom_data(bag_custom_data(path))


def config_run_info(cfg: Any, clock_mode: str = "batch") -> RunInfo:
    """The run description a batch run of ``cfg`` (a RunConfig) writes into its bag, as its
    bag's reader would parse it (rates and parameters as plain YAML values), without the
    YAML round trip (a sweep analyses thousands of runs); ``custom_data`` holds the scalar
    entries only."""
    from feed_axis_sim.params import plain_values, to_plain
    return RunInfo(machine=cfg.machine, clock_mode=clock_mode, rates=plain_values(to_plain(cfg.rates)),
                   parameters=plain_values(cfg.sections),
                   custom_data={"feed_axis_sim.machine": cfg.machine, "feed_axis_sim.clock_mode": clock_mode,
                                "feed_axis_sim.parameter_file": cfg.source})
