"""The parameter schema: load one ROS 2 parameter file, validate it, build frozen parameter objects.

One file per machine serves the nodes (``--ros-args --params-file``) and the batch commands.
The file is a regular ROS 2 parameter file::

    /**:
      ros__parameters:
        machine: servo_axis
        plant:
          motor:
            R: 0.78      # [ohm] source ...

Nested mappings become dotted ROS parameter names (``plant.motor.R``). Every physical value
is SI. Parameter objects are frozen dataclasses whose fields carry a :func:`spec` (unit,
bounds, whether it may change at runtime); :func:`build` turns a mapping into such an object
and refuses anything unknown, mistyped, non-finite or out of range with a message that names
the parameter and the rule.

YAML: rcl reads ``1e-5`` and ``3.0e8`` as doubles while PyYAML (YAML 1.1) reads them as
strings. :func:`load_yaml` uses a loader that resolves floats as YAML 1.2 / rcl do, so both
readers see the same numbers.
"""
from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence


from feed_axis_sim.basics.rosyaml import RosYamlError, load_ros_yaml

__all__ = [
    "ParameterError",
    "Spec",
    "spec",
    "build",
    "load_yaml",
    "load_parameter_file",
    "flatten",
    "unflatten",
    "to_plain",
    "plain_values",
    "suggest",
    "set_by_name",
    "parse_value",
    "RunConfig",
    "RatesParams",
    "RecordingParams",
    "parse_run_config",
    "load_run_config",
    "merge",
    "realtime_profile",
    "runtime_parameters",
    "SchemaEntry",
    "parameter_schema",
    "run_schema",
    "KV_PER_MIN_TO_PER_S",
]

#: kv is entered in 1/min as the CNC shows it: 1000 1/min = 1 (m/min)/mm = 16.67 1/s.
KV_PER_MIN_TO_PER_S = 1.0 / 60.0


class ParameterError(ValueError):
    """A parameter file or value is refused. ``str()`` is one line naming the parameter and rule."""

    def __init__(self, name: str, rule: str) -> None:
        super().__init__(f"parameter '{name}': {rule}" if name else rule)
        self.name = name
        self.rule = rule


@dataclass(frozen=True)
class Spec:
    """Metadata of one parameter field."""

    unit: str = ""
    doc: str = ""
    min: float | None = None          # inclusive unless min_exclusive
    max: float | None = None
    min_exclusive: bool = False
    runtime: bool = False             # may change while a run goes on
    choices: tuple[str, ...] = ()


def spec(default: Any = dataclasses.MISSING, *, unit: str = "", doc: str = "",
         min: float | None = None, max: float | None = None, positive: bool = False,
         runtime: bool = False, choices: tuple[str, ...] = ()) -> Any:
    """A dataclass field with parameter metadata. ``positive`` means > 0."""
    meta = Spec(unit=unit, doc=doc, min=0.0 if positive else min, max=max,
                min_exclusive=positive, runtime=runtime, choices=choices)
    if default is dataclasses.MISSING:
        return field(metadata={"spec": meta})
    if isinstance(default, (list, dict)):
        container: list[Any] | dict[Any, Any] = default
        return field(default_factory=lambda: type(container)(container), metadata={"spec": meta})
    return field(default=default, metadata={"spec": meta})


def field_spec(f: dataclasses.Field[Any]) -> Spec:
    """The parameter metadata of a dataclass field (a default Spec where it has none)."""
    spec: Spec = f.metadata.get("spec", Spec())
    return spec


# --- YAML ----------------------------------------------------------------------------------

def load_yaml(text: str, source: str = "<string>") -> Any:
    """:func:`feed_axis_sim.basics.rosyaml.load_ros_yaml`, a refusal as :class:`ParameterError`."""
    try:
        return load_ros_yaml(text, source)
    except RosYamlError as err:
        raise ParameterError("", str(err)) from err


def load_parameter_file(path: str | Path) -> dict[str, Any]:
    """Read a ROS 2 parameter file and return the nested ``ros__parameters`` mapping.

    Takes the ``/**`` section (or the only node section there is).
    """
    p = Path(path)
    if not p.is_file():
        raise ParameterError("", f"parameter file '{p}' does not exist")
    data = load_yaml(p.read_text(), str(p))
    if not isinstance(data, dict) or not data:
        raise ParameterError("", f"{p}: not a ROS 2 parameter file (expected '/**: ros__parameters: ...')")
    section = data.get("/**")
    if section is None:
        if len(data) != 1:
            raise ParameterError("", f"{p}: expected one node section '/**', found {sorted(data)}")
        section = next(iter(data.values()))
    if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
        raise ParameterError("", f"{p}: the node section has no 'ros__parameters' mapping")
    params: dict[str, Any] = section["ros__parameters"]
    return params


# --- nested <-> dotted -----------------------------------------------------------------------

def flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> {'a.b.c': value} as ROS parameter names."""
    out: dict[str, Any] = {}
    for k, v in mapping.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, name + "."))
        else:
            out[name] = v
    return out


def unflatten(flat: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, v in flat.items():
        node = out
        *head, last = name.split(".")
        for h in head:
            node = node.setdefault(h, {})
        node[last] = v
    return out


# --- building parameter objects ---------------------------------------------------------------

def suggest(key: str, candidates: typing.Iterable[str], prefix: str = "") -> str:
    """`` (did you mean 'PREFIX NAME'?)`` for the candidate closest to ``key``, '' when none is close."""
    near = difflib.get_close_matches(key, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean '{prefix}{near[0]}'?)" if near else ""


def _check_number(name: str, v: Any, s: Spec, want_int: bool) -> float | int:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterError(name, f"expected a number{' [' + s.unit + ']' if s.unit else ''}, "
                             f"got {type(v).__name__} {v!r}")
    if want_int and not (isinstance(v, int) or float(v).is_integer()):
        raise ParameterError(name, f"expected an integer, got {v!r}")
    if not math.isfinite(v):
        raise ParameterError(name, f"must be finite, got {v!r}")
    unit = f" {s.unit}" if s.unit else ""
    if s.min is not None:
        if s.min_exclusive and not v > s.min:
            raise ParameterError(name, f"must be > {s.min:g}{unit}, got {v!r}")
        if not s.min_exclusive and v < s.min:
            raise ParameterError(name, f"must be >= {s.min:g}{unit}, got {v!r}")
    if s.max is not None and v > s.max:
        raise ParameterError(name, f"must be <= {s.max:g}{unit}, got {v!r}")
    return int(v) if want_int else float(v)


def _convert(name: str, tp: Any, v: Any, s: Spec) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(v, Mapping):
            raise ParameterError(name, f"expected a mapping of parameters, got {v!r}")
        return build(typing.cast(type, tp), v, name + ".")
    if tp is float:
        return _check_number(name, v, s, want_int=False)
    if tp is int:
        return _check_number(name, v, s, want_int=True)
    if tp is bool:
        if not isinstance(v, bool):
            raise ParameterError(name, f"expected true or false, got {v!r}")
        return v
    if tp is str:
        if isinstance(v, bool):
            raise ParameterError(name, f"expected a string, got the boolean {v!r} (quote it: ROS reads "
                                 "y, n, yes, no, on, off, true, false unquoted as booleans)")
        if not isinstance(v, str):
            raise ParameterError(name, f"expected a string, got {v!r}")
        if s.choices and v not in s.choices:
            raise ParameterError(name, f"must be one of {', '.join(s.choices)}, got '{v}'"
                                 + suggest(v, s.choices))
        return v
    if origin is tuple:
        (item,) = {a for a in typing.get_args(tp) if a is not Ellipsis}
        if not isinstance(v, (list, tuple)):
            raise ParameterError(name, f"expected a list, got {v!r}")
        return tuple(_convert(f"{name}[{i}]", item, e, s) for i, e in enumerate(v))
    if origin is typing.Union or str(origin) == "types.UnionType":
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if v is None or v == "":
            return None
        return _convert(name, args[0], v, s)
    raise TypeError(f"{name}: unsupported parameter type {tp!r}")


@functools.cache
def _layout(cls: type) -> tuple[dict[str, Any], dict[str, dataclasses.Field[Any]]]:
    """The resolved type hints and the init fields of a parameter class (a class's own, so
    read once: resolving string annotations costs more than validating the values)."""
    return typing.get_type_hints(cls), {f.name: f for f in dataclasses.fields(cls) if f.init}


def build(cls: type, mapping: Mapping[str, Any], prefix: str = "") -> Any:
    """Build the frozen dataclass ``cls`` from a nested mapping, validating every field.

    Unknown keys are refused with the nearest known name; missing fields without a default
    are refused. Cross-field rules live in the dataclass's ``__post_init__`` and raise
    :class:`ParameterError` themselves.
    """
    hints, fields = _layout(cls)
    for key in mapping:
        if key not in fields:
            raise ParameterError(f"{prefix}{key}", "unknown parameter"
                                 + suggest(key, fields, prefix))
    kwargs: dict[str, Any] = {}
    for fname, f in fields.items():
        name = f"{prefix}{fname}"
        if fname not in mapping:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                if dataclasses.is_dataclass(hints[fname]):
                    kwargs[fname] = build(hints[fname], {}, name + ".")
                    continue
                raise ParameterError(name, "missing (no default)")
            continue
        kwargs[fname] = _convert(name, hints[fname], mapping[fname], field_spec(f))
    return cls(**kwargs)


def to_plain(obj: Any) -> Any:
    """A parameter object as nested plain mappings/lists (for recording and JSON)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    if isinstance(obj, tuple):
        return [to_plain(v) for v in obj]
    return obj


def plain_values(v: Any) -> Any:
    """Nested mappings and sequences as plain dicts (str keys) and lists, numpy scalars as
    Python numbers: the values a parameter mapping has after a YAML round trip."""
    if isinstance(v, Mapping):
        return {str(k): plain_values(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [plain_values(x) for x in v]
    if type(v).__module__ == "numpy" and hasattr(v, "item"):     # a numpy scalar
        return v.item()
    return v


@dataclass(frozen=True)
class SchemaEntry:
    """One parameter of the schema: its Python type (float, int, bool, str or tuple[X, ...]) and Spec."""

    type: Any
    spec: Spec

    def check(self, name: str, value: Any) -> Any:
        """``value`` validated and converted as :func:`build` does (a tuple for a list), else
        :class:`ParameterError`."""
        return _convert(name, self.type, value, self.spec)


def parameter_schema(cls: type, prefix: str = "") -> dict[str, SchemaEntry]:
    """Every parameter of the dataclass ``cls`` by dotted name, nested dataclasses walked.

    Fields without a :func:`spec` that are not dataclasses are not parameters
    (``RunConfig.sections``, ``.source``); every field of a parameter class carries one.
    """
    out: dict[str, SchemaEntry] = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if typing.get_origin(tp) is typing.Union or str(typing.get_origin(tp)) == "types.UnionType":
            tp = next(a for a in typing.get_args(tp) if a is not type(None))   # as _convert reads it
        if dataclasses.is_dataclass(tp):
            out.update(parameter_schema(typing.cast(type, tp), f"{prefix}{f.name}."))
        elif f.init and "spec" in f.metadata:
            out[f"{prefix}{f.name}"] = SchemaEntry(tp, field_spec(f))
    return out


def runtime_parameters(cls: type, prefix: str = "") -> dict[str, Spec]:
    """Dotted names of the fields of ``cls`` that may change at runtime."""
    return {n: e.spec for n, e in parameter_schema(cls, prefix).items() if e.spec.runtime}


def run_schema(sections: Mapping[str, type]) -> dict[str, SchemaEntry]:
    """Every parameter a run's file may hold: the run's own (:class:`RunConfig`) and those of
    the machine's ``sections`` (section name -> parameter class, as the machine builds them)."""
    out = parameter_schema(RunConfig)
    for section, cls in sections.items():
        out.update(parameter_schema(cls, section + "."))
    return out


# --- the run: what every machine's file has in common -------------------------------------------

#: top-level sections a parameter file may hold (machine-specific ones are checked by the machine)
RUN_KEYS = ("machine", "clock_mode", "duration", "rates", "recording", "ros", "setpoints_from")
#: parameters rclpy adds to every node by itself; not part of the schema
ROS_OWN_PARAMETERS = ("use_sim_time", "start_type_description_service")


@dataclass(frozen=True, kw_only=True)
class RatesParams:
    """Rates of the schedule. Every rate divides the base tick; the plant steps inside a period."""

    base_tick_hz: int = spec(1000, unit="Hz", positive=True, max=100000, doc="the schedule's tick")
    control_hz: int = spec(1000, unit="Hz", positive=True, doc="command and state streams (the base tick)")
    setpoint_hz: int = spec(1000, unit="Hz", positive=True, doc="setpoint stream")
    monitor_hz: int = spec(1000, unit="Hz", positive=True, doc="tcp_deviation stream")
    joint_states_hz: int = spec(100, unit="Hz", positive=True,
                                doc="sensor_msgs/JointState publication (ROS cell interface)")
    clock_hz: int = spec(100, unit="Hz", positive=True,
                         doc="/clock publication in lockstep (simulated time for use_sim_time nodes)")
    plant_substeps: int = spec(10, positive=True, max=10000, doc="plant steps per control period")
    command_delay_ticks: int = spec(0, min=0, max=100, unit="periods",
                                    doc="the drive's transport delay d: the command computed from state k "
                                        "acts over period k + d (a fieldbus's fixed cycle offset)")
    command_watchdog_ticks: int = spec(100, positive=True, max=100000, unit="periods",
                                       doc="realtime: consecutive missed command slots after which the drive "
                                           "goes to its safe state, zero volts (a fieldbus sync watchdog)")
    drive_velocity_loop_hz: int = spec(0, min=0, max=100000, unit="Hz",
                                       doc="0: the NC closes the velocity loop and commands armature voltages; "
                                           "> 0: the drive closes it at this rate and the NC commands motor "
                                           "speeds (cyclic synchronous velocity, CiA 402 CSV)")

    def __post_init__(self) -> None:
        for name in ("control_hz", "setpoint_hz", "monitor_hz", "clock_hz", "joint_states_hz"):
            r = getattr(self, name)
            if self.base_tick_hz % r:
                raise ParameterError(f"rates.{name}", f"{r} Hz does not divide the base tick "
                                     f"{self.base_tick_hz} Hz (rates are integer divisors of the base tick)")
        if self.control_hz != self.base_tick_hz:
            raise ParameterError("rates.control_hz", "the control rate is the base tick "
                                 f"({self.base_tick_hz} Hz): set them equal")
        if v := self.drive_velocity_loop_hz:
            steps = self.control_hz * self.plant_substeps
            if v % self.control_hz or steps % v:
                raise ParameterError("rates.drive_velocity_loop_hz", f"{v} Hz must be a multiple of the control "
                                     f"rate {self.control_hz} Hz and divide the plant's {steps} steps a second")

    @property
    def velocity_periods(self) -> int:
        """The drive's velocity-loop periods in a control period (0: the NC closes the loop)."""
        return self.drive_velocity_loop_hz // self.control_hz

    def divider(self, rate_hz: int) -> int:
        return self.base_tick_hz // rate_hz

    @property
    def control_period(self) -> float:
        return 1.0 / self.control_hz

    @property
    def plant_step(self) -> float:
        return 1.0 / (self.control_hz * self.plant_substeps)


@dataclass(frozen=True, kw_only=True)
class RecordingParams:
    """What the recorder writes, named after ``ros2 bag record``'s options."""

    topics: tuple[str, ...] = spec(("setpoint", "command", "state", "tcp_deviation", "run_status"),
                                   doc="topics the recorder writes into the bag: relative names in the machine's "
                                       "namespace, absolute ones as given (ros2 bag record --topics)")
    regex: str = spec("", doc="also every topic whose name contains a match of this regular expression "
                              "('' = none; ros2 bag record --regex)")
    exclude_regex: str = spec("", doc="no topic whose name contains a match of this regular expression "
                                      "('' = none; ros2 bag record --exclude-regex)")
    polling_interval: float = spec(0.1, unit="s", positive=True, max=60.0,
                                   doc="how often the recorder looks for new topics to record on the graph "
                                       "(ros2 bag record --polling-interval)")
    max_bag_size: int = spec(0, unit="B", min=0, doc="split the bag once a file holds this many bytes (0: never; "
                                                      "ros2 bag record --max-bag-size)")
    max_bag_duration: float = spec(0.0, unit="s", min=0.0,
                                   doc="split the bag once a file spans this much recorded time (0: never; "
                                       "ros2 bag record --max-bag-duration)")
    compression: str = spec("none", choices=("none", "zstd"), doc="MCAP chunk compression")

    def __post_init__(self) -> None:
        for name in ("regex", "exclude_regex"):
            try:
                re.compile(getattr(self, name))
            except re.error as err:
                raise ParameterError(f"recording.{name}", f"not a regular expression: {err}") from None


@dataclass(frozen=True, kw_only=True)
class RosParams:
    """How the machine appears in a ROS cell."""

    joint_names: tuple[str, ...] = spec(("x",), doc="one joint per axis, in the machine's axis order")
    frame_id: str = spec("machine", doc="frame of the machine's base (header.frame_id)")
    realtime_priority: int = spec(0, min=0, max=99,
                                  doc="realtime mode: SCHED_FIFO priority of the plant, controller and "
                                      "generator processes, as ros2_control's thread_priority (0: normal)")
    # the robot description (feed_axis_sim/description, urdf/): what the file holds nowhere else
    tcp_magnification: float = spec(1000.0, positive=True,
                                    doc="tcp_actual frame = tcp_nominal + magnification x (actual - nominal TCP), "
                                        "so that a deviation of micrometres shows in RViz and Foxglove")
    travel_min: tuple[float, ...] = spec((), unit="m", doc="per joint: the description's lower travel limit "
                                         "(a machine with a limits section takes limits.travel_min)")
    travel_max: tuple[float, ...] = spec((), unit="m", doc="per joint: the description's upper travel limit "
                                         "(a machine with a limits section takes limits.travel_max)")
    v_max: tuple[float, ...] = spec((), unit="m/s", doc="per joint: the description's velocity limit "
                                    "(a machine with a limits section takes limits.v_max)")


#: ``duration`` of a run with no end (any negative value): realtime, until the cell stops it
#: (Ctrl-C, SIGTERM); a lockstep or batch run must end
NO_END = -1.0

MACHINES = ("servo_axis", "stepper_stage", "gantry")
CLOCK_MODES = ("lockstep", "realtime")


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """A validated parameter file: the run settings plus the machine's own sections (raw)."""

    machine: str = spec(choices=MACHINES, doc="which machine this file describes")
    clock_mode: str = spec(choices=CLOCK_MODES, doc="lockstep: simulated time, deterministic; "
                                                    "realtime: wall-clock loops")
    duration: float = spec(unit="s", doc="simulated time of the run (0: the machine's own cycle; "
                                         f"{NO_END:g}, any negative value: no end, realtime only, until stopped)")
    rates: RatesParams
    recording: RecordingParams
    ros: RosParams
    setpoints_from: str = spec(doc="a bag whose setpoint stream replaces the generator's ('' = none)")
    sections: dict[str, Any]      # the whole nested mapping, as loaded (recorded into bags)
    source: str = ""

    @property
    def endless(self) -> bool:
        """A run with no end (``duration`` < 0, :data:`NO_END`): realtime until it is stopped."""
        return self.duration < 0

    def with_overrides(self, **kw: Any) -> "RunConfig":
        """A copy with run settings replaced (clock_mode, duration), re-validated."""
        m = dict(self.sections)
        m.update(kw)
        return parse_run_config(m, self.source)


_RUN_FIELDS = {f.name: field_spec(f) for f in dataclasses.fields(RunConfig)}


def parse_run_config(mapping: Mapping[str, Any], source: str = "") -> RunConfig:
    """Validate the run-level part of a nested parameter mapping."""
    mapping = {k: v for k, v in mapping.items() if k not in ROS_OWN_PARAMETERS}
    machine = mapping.get("machine")
    if machine is None:
        raise ParameterError("machine", "missing: say which machine this file describes "
                             f"({', '.join(MACHINES)})")
    if machine not in MACHINES:
        raise ParameterError("machine", f"unknown machine type '{machine}', expected one of "
                             f"{', '.join(MACHINES)}" + suggest(str(machine), MACHINES))
    mode = mapping.get("clock_mode", "lockstep")
    if mode not in CLOCK_MODES:
        raise ParameterError("clock_mode", f"must be lockstep or realtime, got {mode!r}")
    raw = mapping.get("duration", 0.0)
    if isinstance(raw, float) and math.isinf(raw):
        raise ParameterError("duration", f"must be finite, got {raw!r} (a run with no end: duration {NO_END:g})")
    duration = _check_number("duration", raw, _RUN_FIELDS["duration"], False)
    if duration < 0 and mode != "realtime":
        raise ParameterError("duration", f"{duration:g} (no end) needs clock_mode realtime: a lockstep run must "
                             "end (it runs as fast as the machine allows); give a duration >= 0")
    rates = build(RatesParams, mapping.get("rates", {}) or {}, "rates.")
    recording = build(RecordingParams, mapping.get("recording", {}) or {}, "recording.")
    ros = build(RosParams, mapping.get("ros", {}) or {}, "ros.")
    setpoints_from = mapping.get("setpoints_from", "") or ""
    if not isinstance(setpoints_from, str):
        raise ParameterError("setpoints_from", f"expected the path of a bag, got {setpoints_from!r}")
    if setpoints_from and not Path(setpoints_from).exists():
        raise ParameterError("setpoints_from", f"bag '{setpoints_from}' does not exist")
    return RunConfig(machine=machine, clock_mode=mode, duration=float(duration), rates=rates,
                     recording=recording, ros=ros, setpoints_from=setpoints_from, sections=dict(mapping),
                     source=source)


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` applied to ``base``, nested mapping by mapping, as rcl applies a second
    ``--params-file`` over the first (a value of ``over`` replaces one of ``base``)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def realtime_profile(path: str | Path) -> Path | None:
    """The machine's realtime profile beside its parameter file, ``realtime/<file name>``:
    the rates and gains its realtime run holds on a small machine (None: it has none)."""
    p = Path(path).parent / "realtime" / Path(path).name
    return p if p.is_file() else None


def load_run_config(path: str | Path, overlays: Sequence[str | Path] = ()) -> RunConfig:
    """The run configuration of a parameter file and the files applied over it, in order."""
    mapping = load_parameter_file(path)
    for o in overlays:
        mapping = merge(mapping, load_parameter_file(o))
    return parse_run_config(mapping, " + ".join(str(p) for p in (path, *overlays)))


def set_by_name(mapping: Mapping[str, Any], name: str, value: Any) -> dict[str, Any]:
    """A copy of a nested mapping with the dotted parameter ``name`` set (``--set NAME=VALUE``).

    The result is validated when it is built, so a misspelt name is refused there with the
    nearest known name.
    """
    flat = flatten(mapping)
    flat[name] = value
    return unflatten(flat)


def parse_value(text: str) -> Any:
    """A ``--set`` value as YAML would read it in the parameter file."""
    return load_yaml(text, "--set")
