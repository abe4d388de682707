"""The shipped view configurations: a Foxglove layout (``foxglove/<machine>.json``) and an RViz
configuration (``rviz/<machine>.rviz``) per machine, generated here from the machine's
parameter file so that their topics, fields and frames are the suite's.

    python -m feed_axis_sim.description.views [ROOT]     # rewrites ROOT/foxglove/*.json, ROOT/rviz/*.rviz

Foxglove: a 3D panel (the URDF from ``robot_description``, the frames of ``tf`` / ``tf_static``
with ``tcp_nominal`` and ``tcp_actual`` labelled, following the base frame), and plots of the
following error per axis (``command.following_error``; the open-loop stepper: its table's
error against the ideal pulse position), the TCP deviation X / Y / Z
(``tcp_deviation.deviation``) and the motor current per motor (``state.motor_current``).
RViz: grid, RobotModel on ``/robot_description`` (transient local), TF with frame names.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import yaml

from feed_axis_sim.description.model import MACHINE_AXES, TCP_ACTUAL, TCP_NOMINAL, TOOL_FRAME
from feed_axis_sim.params import RunConfig, load_run_config

__all__ = ["foxglove_layout", "rviz_config", "VIEW_DISTANCE", "write_views"]

#: [m] the camera's distance to the machine (its size)
VIEW_DISTANCE = {"servo_axis": 2.0, "stepper_stage": 0.15, "gantry": 5.0}
_COLOURS = ("#e15759", "#4e79a7", "#59a14f")


def _plot(title: str, paths: list[tuple[str, str]]) -> dict[str, Any]:
    return {"paths": [{"value": v, "enabled": True, "timestampMethod": "headerStamp", "label": label,
                       "color": _COLOURS[i % 3]} for i, (v, label) in enumerate(paths)],
            "foxglovePanelTitle": title, "showLegend": True, "legendDisplay": "floating",
            "showXAxisLabels": True, "showYAxisLabels": True, "isSynced": True, "xAxisVal": "timestamp"}


def foxglove_layout(cfg: RunConfig) -> dict[str, Any]:
    """The Foxglove layout of the machine of ``cfg`` (topics of a machine in the root namespace)."""
    axes = MACHINE_AXES[cfg.machine]
    base = cfg.ros.frame_id
    joints = cfg.ros.joint_names
    three_d = {
        "followTf": base, "followMode": "follow-pose",
        "cameraState": {"perspective": True, "distance": VIEW_DISTANCE[cfg.machine], "phi": 60.0,
                        "thetaOffset": 45.0, "targetOffset": [0.0, 0.0, 0.0], "target": [0.0, 0.0, 0.0],
                        "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01, "far": 500.0},
        "scene": {"transforms": {"showLabel": True, "axisScale": 0.2 * VIEW_DISTANCE[cfg.machine]}},
        "transforms": {f"frame:{f}": {"visible": True} for f in (base, TOOL_FRAME, TCP_NOMINAL, TCP_ACTUAL)},
        "topics": {},
        "layers": {
            "grid": {"layerId": "foxglove.Grid", "instanceId": "grid", "label": "Grid", "visible": True,
                     "frameLocked": True, "frameId": base, "size": 2.0 * VIEW_DISTANCE[cfg.machine],
                     "divisions": 20, "lineWidth": 1, "color": "#80808080", "position": [0, 0, 0],
                     "rotation": [0, 0, 0], "order": 1},
            "urdf": {"layerId": "foxglove.Urdf", "instanceId": "urdf", "label": cfg.machine, "visible": True,
                     "frameLocked": True, "sourceType": "topic", "topic": "/robot_description", "url": "",
                     "filePath": "", "parameter": "", "framePrefix": "", "displayMode": "visual",
                     "fallbackColor": "#ffffff", "order": 2},
        },
    }
    if cfg.machine == "stepper_stage":     # open loop: the table against the ideal pulse position
        following = _plot("position error [m] (table - ideal pulse position: tcp_deviation.deviation)",
                          [("/tcp_deviation.deviation[0]", joints[0])])
    else:
        following = _plot("following error [m] (command.following_error)",
                          [(f"/command.following_error[{i}]", j) for i, j in enumerate(joints)])
    deviation = _plot(f"TCP deviation [m] (tcp_deviation.deviation; tcp_actual shows it x{cfg.ros.tcp_magnification:g})",
                      [(f"/tcp_deviation.deviation[{i}]", c) for i, c in enumerate("XYZ")])
    current = _plot("motor current [A] (state.motor_current)",
                    [(f"/state.motor_current[{i}]", a) for i, a in enumerate(axes)])
    return {
        "configById": {"3D!machine": three_d, "Plot!following_error": following, "Plot!tcp_deviation": deviation,
                       "Plot!motor_current": current},
        "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
        "layout": {"direction": "row", "first": "3D!machine", "splitPercentage": 55,
                   "second": {"direction": "column", "first": "Plot!following_error", "splitPercentage": 33,
                              "second": {"direction": "column", "first": "Plot!tcp_deviation",
                                         "second": "Plot!motor_current", "splitPercentage": 50}}},
    }


def _topic(value: str, durability: str = "Volatile") -> dict[str, Any]:
    return {"Depth": 1 if durability != "Volatile" else 5, "Durability Policy": durability,
            "History Policy": "Keep Last", "Reliability Policy": "Reliable", "Value": value}


def rviz_config(cfg: RunConfig) -> dict[str, Any]:
    """The RViz 2 configuration of the machine of ``cfg``: fixed frame = ``ros.frame_id``."""
    d = VIEW_DISTANCE[cfg.machine]
    displays = [
        {"Class": "rviz_default_plugins/Grid", "Name": "Grid", "Enabled": True, "Value": True, "Alpha": 0.5,
         "Cell Size": round(d / 10.0, 6), "Plane Cell Count": 20, "Plane": "XY", "Color": "160; 160; 164",
         "Reference Frame": "<Fixed Frame>"},
        {"Class": "rviz_default_plugins/RobotModel", "Name": "RobotModel", "Enabled": True, "Value": True,
         "Alpha": 1, "Description Source": "Topic", "Description File": "",
         "Description Topic": _topic("/robot_description", "Transient Local"), "TF Prefix": "",
         "Visual Enabled": True, "Collision Enabled": False, "Update Interval": 0},
        {"Class": "rviz_default_plugins/TF", "Name": "TF", "Enabled": True, "Value": True,
         "Show Names": True, "Show Axes": True, "Show Arrows": True, "Marker Scale": round(0.5 * d, 6),
         "Update Interval": 0, "Frame Timeout": 15,
         "Frames": {"All Enabled": True}},
    ]
    return {
        "Panels": [{"Class": "rviz_common/Displays", "Name": "Displays"},
                   {"Class": "rviz_common/Views", "Name": "Views"}],
        "Visualization Manager": {
            "Class": "", "Name": "root", "Enabled": True, "Displays": displays,
            "Global Options": {"Fixed Frame": cfg.ros.frame_id, "Background Color": "48; 48; 48", "Frame Rate": 30},
            "Tools": [{"Class": "rviz_default_plugins/Interact"}, {"Class": "rviz_default_plugins/MoveCamera"},
                      {"Class": "rviz_default_plugins/Measure"}],
            "Transformation": {"Current": {"Class": "rviz_default_plugins/TF"}},
            "Value": True,
            "Views": {"Current": {"Class": "rviz_default_plugins/Orbit", "Name": "Current View",
                                  "Distance": d, "Focal Point": {"X": 0.0, "Y": 0.0, "Z": 0.0},
                                  "Pitch": 0.6, "Yaw": 0.8, "Target Frame": "<Fixed Frame>", "Value": "Orbit (rviz)"},
                      "Saved": None},
        },
    }


def write_views(root: Path) -> list[Path]:
    """Write ``root/foxglove/<machine>.json`` and ``root/rviz/<machine>.rviz`` for the shipped files."""
    out = []
    for machine in MACHINE_AXES:
        cfg = load_run_config(root / "config" / f"{machine}.yaml")
        for sub, name, text in (
                ("foxglove", f"{machine}.json", json.dumps(foxglove_layout(cfg), indent=2) + "\n"),
                ("rviz", f"{machine}.rviz", yaml.safe_dump(rviz_config(cfg), sort_keys=False))):
            p = root / sub / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text)
            out.append(p)
    return out


if __name__ == "__main__":
    for path in write_views(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[2]):
        print(path)
