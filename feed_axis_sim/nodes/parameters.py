"""The suite nodes' ROS parameters: read at start-up, changed at runtime through the
standard parameter services (``ros2 param``, ``feed-axis-sim param``), validated by the
schema of :mod:`feed_axis_sim.params`."""
from __future__ import annotations

from typing import Any, Callable

from rcl_interfaces.msg import SetParametersResult

from feed_axis_sim.params import ROS_OWN_PARAMETERS, ParameterError, build, runtime_parameters, unflatten

__all__ = ["SUITE_PARAMETERS", "SuiteParameters"]

#: node-level parameters set by the launcher (not part of a machine's parameter file).
#: peers: listeners of the setpoint and state streams (controller, monitor, recorder);
#: wait_for: comma-separated node names whose "ready" the plant awaits before tick 0
SUITE_PARAMETERS = {"peers": 0, "wait_for": "", "status_file": "", "record_dir": "", "run_name": ""}


class SuiteParameters:
    """Mixin of :class:`feed_axis_sim.nodes.common.SuiteNode` (an rclpy Node): the machine's
    parameters from the node's overrides, and the runtime-change rules."""

    #: node-level parameters of this node beyond SUITE_PARAMETERS, with their defaults
    NODE_PARAMETERS: dict[str, Any] = {}

    def read_parameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """(the machine's parameters by dotted name, the node-level ones with defaults filled
        in); registers the on-set callback."""
        flat = {n: p.value for n, p in self.get_parameters_by_prefix("").items()}
        for n in ROS_OWN_PARAMETERS:
            flat.pop(n, None)
        suite = {k: flat.pop(k, d) for k, d in {**SUITE_PARAMETERS, **self.NODE_PARAMETERS}.items()}
        self._flat = dict(flat)
        self._runtime_sections: list[tuple[str, type, dict, Callable[[Any], None]]] = []
        self._runtime_node: dict[str, tuple[Callable[[Any], str | None], Callable[[Any], None]]] = {}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        return flat, suite

    def enable_runtime_parameters(self, section: str, params_cls: type,
                                  apply: Callable[[Any], None]) -> None:
        """Let ``section.*`` parameters change while running (``ros2 param set``).

        A change is validated by building ``params_cls`` from the whole section with the new
        values (the same schema as at start-up); a refused change leaves the old value and
        the node running. Fields not marked runtime in the schema are structural.
        """
        self._runtime_sections.append((section, params_cls, runtime_parameters(params_cls, section + "."), apply))

    def enable_runtime_node_parameter(self, name: str, check: Callable[[Any], str | None],
                                      apply: Callable[[Any], None]) -> None:
        """A node-level parameter that may change while running: ``check(value)`` returns why
        a value is refused (None: accepted)."""
        self._runtime_node[name] = (check, apply)

    def _on_set_parameters(self, params: list):
        """Every parameter change of this node: accepted whole or refused whole with a reason;
        whatever no runtime section or node-level rule allows is refused (structural, or not a
        parameter of this node), so nothing is ever silently taken and ignored."""
        changes = {p.name: p.value for p in params}
        updates: list[tuple[Callable[[Any], None], Any]] = []
        for name, value in changes.items():
            if name in ROS_OWN_PARAMETERS:
                continue
            if name in self._runtime_node:
                check, apply = self._runtime_node[name]
                why = check(value)
                if why:
                    return SetParametersResult(successful=False, reason=f"parameter '{name}': {why}")
                updates.append((apply, value))
            elif not any(name in allowed for _, _, allowed, _ in self._runtime_sections):
                known = name in self._flat or name in self.suite
                why = ("is structural and cannot change at runtime (restart with a new parameter file)"
                       if known else "is not a parameter of this node")
                return SetParametersResult(successful=False, reason=f"parameter '{name}' {why}")
        flat = dict(self._flat)
        flat.update({k: v for k, v in changes.items() if k in self._flat})
        for section, params_cls, allowed, apply in self._runtime_sections:
            if any(name in allowed for name in changes):
                try:
                    updates.append((apply, build(params_cls, unflatten(flat).get(section, {}), section + ".")))
                except ParameterError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        for apply, value in updates:
            apply(value)
        self._flat = flat
        if updates:
            self.get_logger().info(f"runtime parameters changed: {changes}")
        return SetParametersResult(successful=True)

