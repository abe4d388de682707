"""package.xml says what the package needs: every module the package and its tests import is
declared under its rosdep key, and every declared key is used, so `rosdep install --from-paths
src --ignore-src` on a fresh machine installs what `colcon build` and `colcon test` need.

The keys are rosdep's own: ROS packages by name (the Kilted distribution), system and Python
packages as rosdep's base.yaml / python.yaml name them (checked against ros/rosdistro)."""
from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: import name -> rosdep key, where the two differ (a ROS package's key is its import name)
PYTHON_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "numba": "python3-numba",
    "rosbags": "python3-rosbags-pip",
    "mcap": "mcap-ros2-support",          # mcap-ros2-support requires mcap; mcap has no key of its own
    "mcap_ros2": "mcap-ros2-support",
    "pytest": "python3-pytest",
    "hypothesis": "python3-hypothesis",
    "psutil": "python3-psutil",
    "PIL": "python3-pil",
    "mpl_toolkits": "python3-matplotlib",   # matplotlib's own 3D axes
}
#: ROS packages the package imports (their rosdep key is their name)
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "ament_index_python", "launch", "launch_ros", "std_msgs", "sensor_msgs",
                "diagnostic_msgs", "trajectory_msgs", "rosgraph_msgs", "builtin_interfaces", "xacro", "geometry_msgs",
                "tf2_msgs"}
#: no rosdep key: `feed-axis-sim sweep` alone needs them, an optional extra (README)
OPTIONAL = {"dask", "distributed", "pyarrow"}
#: keys used by other means than a Python import
NOT_IMPORTED = {
    "ament_cmake", "ament_cmake_python", "rosidl_default_generators", "ament_cmake_pytest",   # CMakeLists.txt
    "std_msgs", "builtin_interfaces", "action_msgs", "unique_identifier_msgs",                 # the interfaces' deps
    "rosidl_default_runtime",                                                                  # the generated code's
    "python3-pytest-timeout",                                                                  # setup.cfg `timeout`
    "python3-yourdfpy-pip",                                             # pytest.importorskip in test/description
    "robot_state_publisher",                                            # started by the launch files
}


def _declared() -> dict[str, set[str]]:
    root = ET.parse(ROOT / "package.xml").getroot()
    tags: dict[str, set[str]] = {}
    for el in root:
        tags.setdefault(el.tag, set()).add((el.text or "").strip())
    run = tags.get("depend", set()) | tags.get("exec_depend", set())
    build = tags.get("depend", set()) | tags.get("build_depend", set()) | tags.get("buildtool_depend", set())
    return {"run": run, "build": build, "test": tags.get("test_depend", set())}


def _imports(*folders: str) -> dict[str, set[str]]:
    """Top-level module -> the files importing it, over the .py files of ``folders``, stdlib, the
    package itself and the folders' own modules left out."""
    files = [f for d in folders for f in (ROOT / d).rglob("*.py")]
    own = {f.stem for f in files} | {"feed_axis_sim"}
    found: dict[str, set[str]] = {}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module] if isinstance(node, ast.ImportFrom) and node.module and not node.level
                     else [])
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in own:
                    found.setdefault(top, set()).add(str(f.relative_to(ROOT)))
    return found


def _key(module: str) -> str:
    if module in PYTHON_KEYS:
        return PYTHON_KEYS[module]
    assert module in ROS_PACKAGES or module in OPTIONAL, f"{module}: no rosdep key known; add it to this test's table"
    return module


def test_every_module_the_package_imports_is_a_declared_run_dependency():
    imported = _imports("feed_axis_sim", "launch")
    missing = {_key(m): sorted(f)[:3] for m, f in imported.items() if m not in OPTIONAL}
    missing = {k: f for k, f in missing.items() if k not in _declared()["run"]}
    assert not missing, f"imported but not an exec_depend/depend of package.xml: {missing}"


def test_every_module_the_tests_import_is_declared_for_the_tests():
    declared = _declared()
    imported = _imports("test")
    missing = {_key(m): sorted(f)[:3] for m, f in imported.items() if m not in OPTIONAL}
    missing = {k: f for k, f in missing.items() if k not in declared["run"] | declared["test"]}
    assert not missing, f"imported by the tests but not declared: {missing}"


def test_every_declared_key_is_used():
    declared = _declared()
    used = {_key(m) for m in _imports("feed_axis_sim", "launch", "test")} | NOT_IMPORTED
    unused = (declared["run"] | declared["test"] | declared["build"]) - used
    assert not unused, f"declared in package.xml but used nowhere: {sorted(unused)}"


def test_keys_used_by_other_means_are_where_they_are_used():
    cmake = (ROOT / "CMakeLists.txt").read_text()
    for pkg in ("ament_cmake", "ament_cmake_python", "rosidl_default_generators", "ament_cmake_pytest",
                "action_msgs", "unique_identifier_msgs"):
        assert re.search(rf"find_package\({pkg}\b", cmake), pkg
    assert re.search(r"^timeout\s*=", (ROOT / "setup.cfg").read_text(), re.M), "pytest-timeout's option"
    assert "importorskip(\"yourdfpy\")" in "".join(f.read_text() for f in (ROOT / "test").rglob("*.py"))
    assert "robot_state_publisher" in (ROOT / "feed_axis_sim/launch_description.py").read_text()


def test_the_optional_extras_are_imported_by_the_sweep_alone_and_documented():
    imported = _imports("feed_axis_sim")
    for mod in OPTIONAL & imported.keys():
        outside = {f for f in imported[mod] if not f.startswith("feed_axis_sim/sweep/")}
        assert not outside, f"{mod} (optional, no rosdep key) imported outside feed_axis_sim/sweep: {outside}"
    readme = (ROOT / "README.md").read_text()
    assert all(m in readme for m in OPTIONAL)
