"""The core (models, control, monitor, sim with sim.runtime, analysis, bag, description, and the node graph)
imports no rclpy: it runs and is tested without ROS; the nodes are the only ROS edge."""
from __future__ import annotations

import subprocess
import sys

CORE = ("models", "control", "monitor", "sim", "sim.runtime", "analysis", "bag", "description")

_PROBE = f"""
import importlib, pkgutil, sys
import feed_axis_sim, feed_axis_sim.graph
for layer in {CORE!r}:
    pkg = importlib.import_module("feed_axis_sim." + layer)
    for m in pkgutil.iter_modules(pkg.__path__, pkg.__name__ + "."):
        importlib.import_module(m.name)
bad = sorted(m for m in sys.modules if m == "rclpy" or m.startswith(("rclpy.", "rosidl", "rcl_")))
print(",".join(bad))
"""


def test_the_core_imports_no_rclpy():
    out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"the core imports ROS: {out.stdout.strip()}"
