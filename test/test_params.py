"""The parameter schema: one file, two readers, clear refusals."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from feed_axis_sim.params import ParameterError, load_parameter_file, load_run_config, load_yaml
from feed_axis_sim.sim.machines import build_machine

CONFIG = Path(__file__).resolve().parents[1] / "config"


def test_plain_exponents_read_as_floats_as_rcl_reads_them():
    # PyYAML alone reads 1e-5 and 3.0e8 as strings (YAML 1.1); rcl reads doubles
    d = load_yaml("a: 1e-5\nb: 3.0e8\nc: 1.0e+8\nd: 7\ne: .inf\nf: '1e3'\n")
    assert d == {"a": 1e-5, "b": 3.0e8, "c": 1.0e8, "d": 7, "e": float("inf"), "f": "1e3"}
    assert isinstance(d["d"], int)


def test_rcl_reads_the_same_values_as_the_batch_loader(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    a: 1e-5\n    b: 3.0e8\n    c: 1.0e+8\n    d: 7\n"
                 "    e: y\n    f: 'y'\n    g: off\n")
    code = textwrap.dedent(f"""
        import rclpy
        from rclpy.node import Node
        rclpy.init(args=["--ros-args", "--params-file", "{f}"])
        n = Node("probe", automatically_declare_parameters_from_overrides=True)
        print(repr({{k: n.get_parameter(k).value for k in "abcdefg"}}))
        rclpy.shutdown()
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert eval(out.stdout.strip()) == load_parameter_file(f)


def _servo_file(tmp_path, servo_config_path, old: str, new: str):
    text = servo_config_path.read_text()
    assert old in text
    f = tmp_path / "servo.yaml"
    f.write_text(text.replace(old, new, 1))
    return f


@pytest.mark.parametrize("old, new, message", [
    ("machine: servo_axis", "machine: servo_axes", "unknown machine type 'servo_axes'"),
    ("        k_T: 0.506", "        k_Tt: 0.506", "parameter 'plant.motor.k_Tt': unknown parameter (did you mean 'plant.motor.k_T'?)"),
    ("        R: 0.9 ", "        R: -0.9 ", "parameter 'plant.motor.R': must be > 0 ohm, got -0.9"),
    ("        R: 0.9 ", "        R: .nan ", "parameter 'plant.motor.R': must be finite"),
    ("        R: 0.9 ", "        R: fast ", "parameter 'plant.motor.R': expected a number [ohm], got str 'fast'"),
    ("      setpoint_hz: 1000", "      setpoint_hz: 300", "parameter 'rates.setpoint_hz': 300 Hz does not divide the base tick"),
    ("      waypoints: [0.8, 0.4]", "      waypoints: [0.9, 0.4]", "parameter 'setpoint.waypoints[0]': 0.9 m is outside the travel"),
    ("      kv_per_min: 2725.0", "      kv_per_min: 0.0", "parameter 'controller.kv_per_min': must be > 0"),
], ids=["machine", "misspelt", "negative", "nan", "wrong-type", "rate-divisor", "travel", "zero-gain"])
def test_bad_values_are_refused_naming_the_parameter(tmp_path, servo_config_path, old, new, message):
    f = _servo_file(tmp_path, servo_config_path, old, new)
    with pytest.raises(ParameterError) as err:
        build_machine(load_run_config(f))
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_cli_reports_a_bad_file_in_one_line_without_traceback(tmp_path, servo_config_path):
    f = _servo_file(tmp_path, servo_config_path, "        k_T: 0.506", "        k_T: -1")
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "simulate", str(f)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip() == "feed-axis-sim: error: parameter 'plant.motor.k_T': must be > 0 N m/A, got -1"


def test_missing_file_and_invalid_yaml_are_refused(tmp_path):
    with pytest.raises(ParameterError, match="does not exist"):
        load_run_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    machine: [servo_axis\n")
    with pytest.raises(ParameterError, match="invalid YAML at line"):
        load_run_config(bad)


def test_a_realtime_priority_beyond_sched_fifos_range_is_refused(servo_config_path, tmp_path):
    from feed_axis_sim.params import ParameterError, load_run_config
    bad = tmp_path / "servo.yaml"
    bad.write_text(servo_config_path.read_text().replace("realtime_priority: 0 ", "realtime_priority: 120"))
    with pytest.raises(ParameterError, match="realtime_priority"):
        load_run_config(bad)


# --- the schema walk (what the nodes declare their parameters from) -------------------------------

@pytest.mark.parametrize("machine", ["servo_axis", "stepper_stage", "gantry"])
def test_the_schema_knows_every_parameter_of_each_shipped_file_with_its_type(machine):
    import dataclasses
    import typing

    from feed_axis_sim.params import flatten
    from feed_axis_sim.sim.machines import MACHINE_CLASSES, machine_schema
    schema = machine_schema(machine)
    flat = flatten(load_parameter_file(Path(__file__).resolve().parents[1] / "config" / f"{machine}.yaml"))
    assert set(flat) <= set(schema)
    for name, value in flat.items():
        schema[name].check(name, value)          # every shipped value passes its own entry

    def leaves(cls, prefix=""):                  # every field of the parameter classes
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(hints[f.name]):
                yield from leaves(hints[f.name], f"{prefix}{f.name}.")
            else:
                yield f"{prefix}{f.name}", f
    for section, cls in MACHINE_CLASSES[machine].parameter_classes().items():
        for name, f in leaves(cls, section + "."):
            assert "spec" in f.metadata and name in schema, name      # the walk misses none


def test_the_schema_walk_gives_type_spec_and_runtime_flag():
    from feed_axis_sim.control.cascade import CascadeGains
    from feed_axis_sim.params import parameter_schema, run_schema, runtime_parameters
    from feed_axis_sim.sim.machines import machine_schema
    s = machine_schema("servo_axis")
    kv = s["controller.kv_per_min"]
    assert kv.type is float and kv.spec.unit == "1/min" and kv.spec.min_exclusive and kv.spec.runtime
    assert s["rates.base_tick_hz"].type is int and not s["rates.base_tick_hz"].spec.runtime
    assert s["setpoint.waypoints"].type == tuple[float, ...] and s["ros.joint_names"].type == tuple[str, ...]
    assert s["setpoint.profile"].spec.choices == ("trapezoid", "jerk_limited", "cubic")
    assert s["machine"].spec.choices == ("servo_axis", "stepper_stage", "gantry")
    assert s["duration"].spec.unit == "s" and s["duration"].spec.min is None     # < 0: no end
    assert "sections" not in s and "source" not in s          # RunConfig's own fields, not parameters
    assert set(machine_schema("no_such_machine")) == set(run_schema({}))
    assert runtime_parameters(CascadeGains, "controller.") == {
        n: e.spec for n, e in parameter_schema(CascadeGains, "controller.").items() if e.spec.runtime}
    assert "controller.kv_per_min" in runtime_parameters(CascadeGains, "controller.")
    assert s["plant.motor.R"].check("plant.motor.R", 1) == 1.0     # an integer for a double
    assert s["setpoint.waypoints"].check("setpoint.waypoints", [0.8, 1]) == (0.8, 1.0)
    with pytest.raises(ParameterError, match="must be > 0 ohm"):
        s["plant.motor.R"].check("plant.motor.R", 0.0)


def test_a_parameter_file_applied_over_another_replaces_values_mapping_by_mapping(tmp_path):
    from feed_axis_sim.params import load_run_config, merge
    assert merge({"a": {"b": 1, "c": 2}, "d": 3}, {"a": {"c": 5}}) == {"a": {"b": 1, "c": 5}, "d": 3}
    over = tmp_path / "over.yaml"
    over.write_text("/**:\n  ros__parameters:\n    controller:\n      k_p: 2.5\n")
    cfg = load_run_config(CONFIG / "servo_axis.yaml", [over])
    assert cfg.sections["controller"]["k_p"] == 2.5 and cfg.sections["controller"]["k_i"] == 400.0
    assert cfg.source.endswith("over.yaml")


@pytest.mark.parametrize("machine, hz, substeps", [("servo_axis", 250, 40), ("gantry", 125, 8),
                                                   ("stepper_stage", 200, 50)])
def test_every_machine_has_a_realtime_profile_beside_its_file_with_the_plant_step_of_the_file(machine, hz, substeps):
    from feed_axis_sim.params import load_run_config, realtime_profile
    base = CONFIG / f"{machine}.yaml"
    profile = realtime_profile(base)
    assert profile == CONFIG / "realtime" / f"{machine}.yaml"
    cfg, own = load_run_config(base, [profile]), load_run_config(base)
    assert (cfg.rates.control_hz, cfg.rates.plant_substeps, cfg.rates.command_delay_ticks) == (hz, substeps, 1)
    assert cfg.rates.plant_step == pytest.approx(own.rates.plant_step)
    # the velocity loops stay at the 1 kHz their gains are tuned for, in the drives
    assert cfg.rates.drive_velocity_loop_hz == (0 if machine == "stepper_stage" else 1000)
    assert cfg.ros.realtime_priority == 50


def test_the_nc_closing_the_servo_loop_over_the_fieldbus_needs_its_gains_retuned_for_the_delay():
    """The delay margin the launcher warns about: with the velocity loop in the NC at the
    profile's 4 ms and its command one period late, the file's gains are unstable; the
    profile's drive closes the loop instead (so it has no warning)."""
    from feed_axis_sim.sim.servo_margin import delay_margin_warning, loop_spectral_radius
    from feed_axis_sim.params import load_run_config, merge, load_parameter_file, parse_run_config
    from feed_axis_sim.sim.machines import build_machine
    base, profile = CONFIG / "servo_axis.yaml", CONFIG / "realtime" / "servo_axis.yaml"
    assert delay_margin_warning(load_run_config(base, [profile]), "") is None
    nc = parse_run_config(merge(merge(load_parameter_file(base), load_parameter_file(profile)),
                                {"rates": {"drive_velocity_loop_hz": 0}}), "nc")
    assert loop_spectral_radius(build_machine(nc), 1) > 1.0
    assert "unstable" in delay_margin_warning(nc, "")


def test_a_negative_duration_is_a_realtime_run_with_no_end_and_a_lockstep_one_is_refused(servo_config_path):
    import math

    from feed_axis_sim.params import NO_END, ParameterError, load_run_config
    from feed_axis_sim.sim.machines import build_machine
    from feed_axis_sim.sim.schedule import tick_count
    cfg = load_run_config(servo_config_path)
    rt = cfg.with_overrides(clock_mode="realtime", duration=NO_END)
    assert rt.endless and rt.duration == -1.0 and math.isinf(build_machine(rt).duration)
    assert not cfg.with_overrides(clock_mode="realtime", duration=0.0).endless
    with pytest.raises(ParameterError, match="needs clock_mode realtime: a lockstep run must end"):
        cfg.with_overrides(clock_mode="lockstep", duration=-1.0)
    with pytest.raises(ParameterError, match=r"must be finite, got inf \(a run with no end: duration -1\)"):
        cfg.with_overrides(clock_mode="realtime", duration=math.inf)
    with pytest.raises(ParameterError, match="a batch run must end"):
        tick_count(build_machine(rt).duration, 1000)
