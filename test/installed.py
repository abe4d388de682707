"""Where the package under test is installed: the tests run against a venv or a workspace install alike."""
from __future__ import annotations

from pathlib import Path


def package_prefix() -> Path:
    """The install prefix of feed_axis_sim as `ros2 run` finds it, through the ament index
    (``AMENT_PREFIX_PATH``: a sourced workspace's ``install/`` or the venv)."""
    from ament_index_python.packages import get_package_prefix
    return Path(get_package_prefix("feed_axis_sim"))
