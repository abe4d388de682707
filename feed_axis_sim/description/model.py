"""A machine's robot description from its parameter file: joint limits, the slide forces, the
xacro arguments and the rendered URDF (no rclpy).

The xacro files (``urdf/<machine>.urdf.xacro``) take every value the parameter file holds as
an argument; :func:`xacro_arguments` computes them from the validated run configuration and
:func:`render` renders the URDF with the ``xacro`` package (PyPI ``xacro``, ROS ``xacro``).
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from feed_axis_sim.params import ParameterError, RunConfig
from feed_axis_sim.typing import FloatArray

__all__ = ["JointSpec", "MACHINE_AXES", "joint_specs", "screw_ratios", "peak_torques", "slide_forces",
           "xacro_arguments", "xacro_file", "render", "urdf_dir", "DescriptionError", "TOOL_FRAME", "TCP_NOMINAL",
           "TCP_ACTUAL"]

#: the machine's axes in its own order (the order of joint_states and of ros.joint_names)
MACHINE_AXES = {"servo_axis": ("x",), "stepper_stage": ("x",), "gantry": ("x", "y", "z")}
_UNIT = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
#: the URDF's frame at the TCP of the joint positions (the drives' feedback)
TOOL_FRAME = "tool"
#: the TF frames of the TCP: of the setpoints, and actual with the deviation magnified
TCP_NOMINAL = "tcp_nominal"
TCP_ACTUAL = "tcp_actual"


@dataclass(frozen=True)
class JointSpec:
    """One prismatic joint of the description.

    Attributes
    ----------
    name : str
        As ``joint_states`` names it (``ros.joint_names``).
    axis : tuple
        Unit vector of its motion in the base frame.
    lower, upper : float
        [m] travel.
    velocity : float
        [m/s] the axis's speed limit.
    effort : float
        [N] the largest force at the slide: the motor's peak torque through the screw.
    """

    name: str
    axis: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float
    effort: float


def _machine(cfg: RunConfig) -> Any:
    from feed_axis_sim.sim.machines import build_machine
    return build_machine(cfg)


def screw_ratios(cfg: RunConfig, machine: Any = None) -> tuple[float, ...]:
    """Per joint the screw's transmission h = lead / 2π [m/rad] (direct drives: no gear)."""
    m = machine if machine is not None else _machine(cfg)
    if cfg.machine == "servo_axis":
        return (m.params.plant.h,)
    if cfg.machine == "stepper_stage":
        return (m.plant_params.l,)
    return tuple(a.h for a in (m.drives.x, m.drives.y, m.drives.z))


def peak_torques(cfg: RunConfig, machine: Any = None) -> tuple[float, ...]:
    """Per joint the motor's peak torque [N m]: k_T i_max of the servo motors (the Y axis's two
    motors together), the stepper's holding torque."""
    m = machine if machine is not None else _machine(cfg)
    if cfg.machine == "servo_axis":
        mo = m.params.plant.motor
        return (mo.k_T * mo.i_max,)
    if cfg.machine == "stepper_stage":
        return (m.plant_params.motor.T_hold,)
    return tuple(a.k_T * a.i_max for a in (m.drives.x, m.drives.y, m.drives.z))


def slide_forces(ratios: tuple[float, ...] | FloatArray, torque: FloatArray) -> FloatArray:
    """The force at each slide [N] of the motor torques [N m], F = T / h (an ideal screw: its
    efficiency and the rotating inertia's share of the torque are not taken off)."""
    out: FloatArray = np.asarray(torque, dtype=float) / np.asarray(ratios, dtype=float)
    return out


def _travel(cfg: RunConfig, m: Any, n: int) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    ros = cfg.ros
    lim = getattr(getattr(m, "params", None), "limits", None)
    if lim is not None:
        for name in ("travel_min", "travel_max", "v_max"):
            if getattr(ros, name):
                raise ParameterError(f"ros.{name}", f"this machine's limits are limits.{name}: leave ros.{name} out")
        return (lim.travel_min,) * n, (lim.travel_max,) * n, (lim.v_max,) * n
    out = []
    for name in ("travel_min", "travel_max", "v_max"):
        v = getattr(ros, name)
        if len(v) != n:
            raise ParameterError(f"ros.{name}", f"the description needs one value per joint ({n}), got {len(v)}")
        out.append(tuple(v))
    lo, hi, vel = out
    for i, (a, b, v) in enumerate(zip(lo, hi, vel)):
        if not a < b:
            raise ParameterError("ros.travel_max", f"joint {i}: travel {a:g} .. {b:g} m is empty or reversed")
        if not v > 0:
            raise ParameterError("ros.v_max", f"joint {i}: must be > 0 m/s, got {v:g}")
    return lo, hi, vel


def joint_specs(cfg: RunConfig, machine: Any = None) -> tuple[JointSpec, ...]:
    """The description's joints, in the machine's axis order, with their limits from the file."""
    m = machine if machine is not None else _machine(cfg)
    axes = MACHINE_AXES[cfg.machine]
    names = cfg.ros.joint_names
    if len(names) != len(axes):
        raise ParameterError("ros.joint_names", f"{cfg.machine} has {len(axes)} axes, got {len(names)} joint names")
    lo, hi, vel = _travel(cfg, m, len(axes))
    effort = slide_forces(screw_ratios(cfg, m), np.asarray(peak_torques(cfg, m)))
    return tuple(JointSpec(n, _UNIT[a], lo[i], hi[i], vel[i], float(effort[i]))
                 for i, (n, a) in enumerate(zip(names, axes)))


def _num(v: float) -> str:
    return repr(float(v))


def xacro_arguments(cfg: RunConfig, ros2_control: bool = False, joint_commands_topic: str = "joint_commands",
                    joint_states_topic: str = "joint_states") -> dict[str, str]:
    """The xacro arguments of ``urdf/<machine>.urdf.xacro`` for this parameter file.

    ``ros2_control`` adds the TopicBasedSystem block with the two topics (absolute names where
    the controller manager runs in another namespace than the suite).
    """
    m = _machine(cfg)
    args = {"base_frame": cfg.ros.frame_id, "ros2_control": "true" if ros2_control else "false",
            "joint_commands_topic": joint_commands_topic, "joint_states_topic": joint_states_topic}
    for axis, j in zip(MACHINE_AXES[cfg.machine], joint_specs(cfg, m)):
        args.update({f"joint_{axis}": j.name, f"{axis}_lower": _num(j.lower), f"{axis}_upper": _num(j.upper),
                     f"{axis}_velocity": _num(j.velocity), f"{axis}_effort": _num(j.effort)})
    if cfg.machine == "servo_axis":
        s = m.params.plant.screw
        # the screw drawn at its root diameter
        args.update(m_S=_num(s.m_S), screw_diameter=_num(s.d_r), screw_length=_num(s.length), L_a=_num(s.L_a))
    elif cfg.machine == "stepper_stage":
        args.update(m_T=_num(m.plant_params.nut.m_T))
    else:
        b, g = m.plant_params.bodies, m.plant_params.geometry
        for k in ("m1", "m2", "m3", "m4", "J1x", "J1y", "J1z", "J2x", "J2y", "J2z", "J3x", "J3y", "J3z"):
            args[k] = _num(getattr(b, k))
        for k in ("L", "b2", "c1", "c2", "h3", "h4", "H1", "H2"):
            args[k] = _num(getattr(g, k))
    return args


def urdf_dir() -> Path:
    """The directory of the xacro files: the repository's ``urdf/`` in a source checkout, else
    the installed package's ``share/feed_axis_sim/urdf``."""
    src = Path(__file__).resolve().parents[2] / "urdf"
    if src.is_dir():
        return src
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        d = Path(prefix) / "share" / "feed_axis_sim" / "urdf"
        if d.is_dir():
            return d
    raise FileNotFoundError("cannot find the feed_axis_sim urdf/ directory (install the package's share/)")


def xacro_file(machine: str) -> Path:
    """``urdf/<machine>.urdf.xacro``."""
    return urdf_dir() / f"{machine}.urdf.xacro"


def render(cfg: RunConfig, ros2_control: bool = False, joint_commands_topic: str = "joint_commands",
           joint_states_topic: str = "joint_states") -> str:
    """The URDF of the machine of ``cfg`` (xacro rendered with :func:`xacro_arguments`).

    Raises
    ------
    ImportError
        xacro is not installed.
    DescriptionError
        The xacro files are not found or do not render.
    ParameterError
        The parameter file cannot give the description (:func:`joint_specs`).
    """
    import xacro   # PyPI / ROS xacro; imported here: the rest of the project runs without it
    args = xacro_arguments(cfg, ros2_control, joint_commands_topic, joint_states_topic)
    try:
        path = xacro_file(cfg.machine)
        doc = xacro.process_file(str(path), mappings=args)
    except (OSError, xacro.XacroException) as err:
        raise DescriptionError(f"cannot render the {cfg.machine} description: {err}") from err
    text: str = doc.toprettyxml(indent="  ")
    return text


class DescriptionError(ValueError):
    """The description cannot be rendered (its xacro files not installed, a xacro error)."""

