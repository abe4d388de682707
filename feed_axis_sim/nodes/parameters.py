"""The suite nodes' ROS parameters: declared from the schema of :mod:`feed_axis_sim.params`
with their descriptors (description with the unit, range, choices, read-only), read at
start-up, changed at runtime through the standard parameter services (``ros2 param``,
``feed-axis-sim param``) and validated by the same schema."""
from __future__ import annotations

import math
import typing
from typing import Any, Callable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from feed_axis_sim.params import (ROS_OWN_PARAMETERS, ParameterError, SchemaEntry, Spec, build, parse_value,
                                  runtime_parameters, unflatten)
from feed_axis_sim.sim.machines import machine_schema

__all__ = ["SUITE_PARAMETERS", "NODE_PARAMETER_SPECS", "SuiteParameters", "parameter_descriptor",
           "parameter_type"]

#: node-level parameters (not part of a machine's parameter file); none is needed to start
#: a machine's nodes one by one with the parameter file alone
SUITE_PARAMETERS = {"record": False, "wait_for": "", "startup_timeout": 60.0, "status_file": "",
                    "record_dir": "", "run_name": "", "publish_clock": False}

#: what the node-level parameters mean: SUITE_PARAMETERS and the generator's cell interfaces
#: (nodes/cell.py CELL_PARAMETERS); their defaults stay with those dictionaries
NODE_PARAMETER_SPECS: dict[str, Spec] = {
    "record": Spec(doc="the run records: the plant waits for the recorder before tick 0 (without it, for "
                       "a recorder it discovers on the graph)"),
    "wait_for": Spec(doc="comma-separated node names whose ready the plant awaits before tick 0 ('' = the "
                         "machine's nodes, and the recorder when recording or discovered)"),
    "startup_timeout": Spec(unit="s", min=0.0, min_exclusive=True,
                            doc="how long a node waits for its peers or for the run to start before it "
                                "stops with exit code 1, naming what it waits for"),
    "status_file": Spec(doc="prefix of the node report the launcher collects (<status_file>.<node>.json; '' = none)"),
    "record_dir": Spec(doc="recorder: the directory of the bags ('' = bags)"),
    "publish_clock": Spec(doc="realtime: the plant also publishes /clock (its ROS time of each tick; lockstep "
                              "always publishes simulated time, use_sim_time never)"),
    "run_name": Spec(doc="recorder: the bag's name ('' = run_<date>_<time>)"),
    "command_topic": Spec(doc="ros2_control position commands (sensor_msgs/JointState) on this topic"),
    "position_tolerance": Spec(unit="m", min=0.0, min_exclusive=True,
                               doc="a move_axes goal has arrived when every axis is within it"),
    "settle_timeout": Spec(unit="s", min=0.0, doc="a goal whose setpoint arrived but whose axis is not "
                                                  "within the tolerance by then is aborted"),
    "feedback_hz": Spec(unit="Hz", min=0.0, min_exclusive=True, doc="move_axes feedback rate"),
}

_SCALAR_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
                 bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING}
_ARRAY_TYPES = {float: ParameterType.PARAMETER_DOUBLE_ARRAY, int: ParameterType.PARAMETER_INTEGER_ARRAY,
                bool: ParameterType.PARAMETER_BOOL_ARRAY, str: ParameterType.PARAMETER_STRING_ARRAY}
_INT64 = (-(2 ** 63), 2 ** 63 - 1)
_ARRAY_ITEMS = {Parameter.Type.DOUBLE_ARRAY: Parameter.Type.DOUBLE, Parameter.Type.INTEGER_ARRAY: Parameter.Type.INTEGER}


def parameter_type(tp: Any) -> int:
    """The rcl_interfaces ParameterType of a schema type (float, int, bool, str, tuple[X, ...])."""
    if typing.get_origin(tp) is tuple:
        (item,) = {a for a in typing.get_args(tp) if a is not Ellipsis}
        return int(_ARRAY_TYPES[item])
    return int(_SCALAR_TYPES[tp])


def parameter_descriptor(entry: SchemaEntry, read_only: bool = False) -> ParameterDescriptor:
    """The ParameterDescriptor of a schema entry, as generate_parameter_library gives C++ nodes:
    the doc with the unit as description, the bounds as an (inclusive) range, what a range
    cannot say (choices, a bound that excludes its value) as additional constraints."""
    s = entry.spec
    unit = f" {s.unit}" if s.unit else ""
    rules = []
    if s.min is not None and s.min_exclusive:
        rules.append(f"> {s.min:g}{unit}")
    if s.choices:
        rules.append(f"one of {', '.join(s.choices)}")
    text = " ".join(p for p in (s.doc, f"[{s.unit}]" if s.unit else "") if p)
    d = ParameterDescriptor(type=parameter_type(entry.type), read_only=read_only,
                            description="; ".join(p for p in (text, *rules) if p),
                            additional_constraints="; ".join(rules))
    if entry.type is int and (s.min is not None or s.max is not None):
        # for integers "> m" is exactly ">= m + 1", which an inclusive range can say
        lo = _INT64[0] if s.min is None else (math.floor(s.min) + 1 if s.min_exclusive else math.ceil(s.min))
        hi = _INT64[1] if s.max is None else math.floor(s.max)
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
    elif entry.type is float:
        # FloatingPointRange is inclusive: from_value = m would admit m itself (0 for a
        # resistance), nextafter(m) would read as noise and pre-empt the schema's own reason;
        # so an excluded bound leaves the range open below and is stated in the description
        f_lo = -math.inf if s.min is None or s.min_exclusive else float(s.min)
        f_hi = math.inf if s.max is None else float(s.max)
        if f_lo > -math.inf or f_hi < math.inf:
            d.floating_point_range = [FloatingPointRange(from_value=f_lo, to_value=f_hi, step=0.0)]
    return d


def _same(a: Any, b: Any) -> bool:
    """Parameter values equal (arrays arrive as array.array, lists or tuples)."""
    if isinstance(a, str) or isinstance(b, str) or not (hasattr(a, "__len__") and hasattr(b, "__len__")):
        return type(a) is type(b) and a == b
    return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))


def _number(value: Any) -> Any:
    """A text that reads as a number (YAML 1.2, as rcl and the project's loader read files) as
    that number, else the value unchanged."""
    if isinstance(value, str):
        try:
            v = parse_value(value)
        except ParameterError:
            return value
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return v
    return value


def _as_declared(declared: Parameter.Type, value: Any) -> Any:
    """``value`` as the declared type where that is the same value, else unchanged: an integer
    (or an integral double) for the other, a numeric text (``ros2 param set`` and ``load`` read
    values with PyYAML, YAML 1.1, for which 5e-05 and 2.08e11 are strings) for a number."""
    item = _ARRAY_ITEMS.get(declared)
    if item is not None:
        if isinstance(value, str) or not hasattr(value, "__len__"):
            return value
        items = [_as_declared(item, v) for v in value]
        want = float if item == Parameter.Type.DOUBLE else int
        return items if all(type(v) is want for v in items) else value
    if declared not in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER):
        return value
    v = _number(value)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return value
    if declared == Parameter.Type.DOUBLE:
        return float(v)
    return int(v) if float(v).is_integer() else value


class SuiteParameters(Node):
    """The parameter side of :class:`feed_axis_sim.nodes.suite_node.SuiteNode`: the machine's
    parameters from the node's overrides, declared with their descriptors, and the
    runtime-change rules."""

    #: node-level parameters of this node beyond SUITE_PARAMETERS, with their defaults
    NODE_PARAMETERS: dict[str, Any] = {}
    #: the parameters this node declared from the schema and its node-level ones
    _own: frozenset[str] = frozenset()

    def read_parameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """(the machine's parameters by dotted name, the node-level ones with defaults filled
        in); declares every one with its descriptor and registers the set callbacks.

        The overrides (the parameter file, ``-p``) arrive declared as rcl typed them; each one
        the schema knows is declared again with its descriptor and the schema's type (an
        integer for a double becomes that double). A name the schema does not know stays as
        it came: :func:`feed_axis_sim.params.parse_run_config` refuses it with its nearest
        known name.
        """
        given = {n: p.value for n, p in self.get_parameters_by_prefix("").items() if n not in ROS_OWN_PARAMETERS}
        node_level = {**SUITE_PARAMETERS, **self.NODE_PARAMETERS}
        schema = machine_schema(given.get("machine"))
        declared: list[tuple[str, Any, SchemaEntry]] = []
        for name, value in given.items():
            if name in schema and name not in node_level:
                declared.append((name, schema[name].check(name, value), schema[name]))
        for name, default in node_level.items():
            entry = SchemaEntry(type(default), NODE_PARAMETER_SPECS.get(name, Spec()))
            value = given.get(name, default)
            if isinstance(default, str) and isinstance(value, (int, float)):
                value = str(value)        # `-p run_name:=2024` reaches rcl as an integer
            declared.append((name, entry.check(name, value), entry))
        for name, _, _ in declared:
            if self.has_parameter(name):
                self.undeclare_parameter(name)
        self.declare_parameters("", [(n, list(v) if isinstance(v, tuple) else v, parameter_descriptor(e))
                                     for n, v, e in declared], ignore_override=True)
        flat = {n: v for n, v in given.items() if n not in node_level}
        suite = {n: self.get_parameter(n).value for n in node_level}
        self._own = frozenset(flat) | frozenset(suite)
        self._flat = dict(flat)
        self._runtime_sections: list[tuple[str, type, dict[str, Spec], Callable[[Any], None]]] = []
        self._runtime_node: dict[str, tuple[Callable[[Any], str | None], Callable[[Any], None]]] = {}
        self.add_pre_set_parameters_callback(self._as_declared_types)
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

    def changeable(self, name: str) -> bool:
        """May ``name`` change at runtime on this node (a runtime field of an enabled section,
        or a runtime node-level parameter)?"""
        return name in self._runtime_node or any(name in allowed for _, _, allowed, _ in self._runtime_sections)

    def describe_parameter(self, name: str) -> ParameterDescriptor:
        """rclpy's descriptor, read-only for a parameter of this node that cannot change here.

        read_only is enforced by :meth:`_on_set_parameters` rather than by rclpy's own check,
        which refuses any set: so setting a structural parameter to the value it has is a
        no-op (what ``ros2 param load`` of the node's own file does) and a change is refused
        with the schema's reason.
        """
        d = super().describe_parameter(name)
        if name not in self._own or self.changeable(name) or d.read_only:
            return d
        out = ParameterDescriptor(**{f: getattr(d, f) for f in d.get_fields_and_field_types()})
        out.read_only = True
        return out

    def _as_declared_types(self, params: list[Parameter[Any]]) -> list[Parameter[Any]]:
        """Pre-set: a value of another type that is the same value, as the declared type (an
        INTEGER for a DOUBLE: ``ros2 param set NODE controller.kv_per_min 3000``)."""
        out = []
        for p in params:
            if self.has_parameter(p.name) and p.type_ != Parameter.Type.NOT_SET:
                declared = self.get_parameter(p.name).type_
                value = _as_declared(declared, p.value)
                if value is not p.value:
                    p = Parameter(p.name, declared, value)
            out.append(p)
        return out

    def _on_set_parameters(self, params: list[Parameter[Any]]) -> SetParametersResult:
        """Every parameter change of this node: accepted whole or refused whole with a reason.
        A value equal to the current one is a no-op; any other change that no runtime section
        or node-level rule allows is refused (structural), so nothing is ever silently taken
        and ignored."""
        changes = {p.name: p.value for p in params
                   if p.name not in ROS_OWN_PARAMETERS
                   and not (self.has_parameter(p.name) and _same(self.get_parameter(p.name).value, p.value))}
        updates: list[tuple[Callable[[Any], None], Any]] = []
        for name, value in changes.items():
            if name in self._runtime_node:
                check, apply = self._runtime_node[name]
                why = check(value)
                if why:
                    return SetParametersResult(successful=False, reason=f"parameter '{name}': {why}")
                updates.append((apply, value))
            elif not self.changeable(name):
                return SetParametersResult(successful=False, reason=f"parameter '{name}' is structural and cannot "
                                           "change at runtime (restart with a new parameter file)")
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
