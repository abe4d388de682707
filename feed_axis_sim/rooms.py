"""The package's rooms and which may import which: the one written import contract.

A room is a subpackage (``sim``, ``bag``, ...) or a top-level module (``params``, ``cli``, ...).
Rooms stand on floors; a room imports only rooms on lower floors, never one on its own floor
or above, so no arrow runs up and no circle closes between rooms. Within a room its modules
import each other freely, but without a circle. Names that begin with an underscore are
private to their room. The launch path (what ``launch_description`` imports, directly or
through others) holds nothing of the offline rooms.

``test/test_import_contract.py`` checks every import of every module of the package against
this table (the function-level imports too).
"""
from __future__ import annotations

__all__ = ["DEBTS", "FLOORS", "LAUNCH_PATH_ROOT", "OFFLINE_ROOMS", "PACKAGE", "floor_of"]

PACKAGE = "feed_axis_sim"

#: floors, lowest first: the rooms on each (``""`` is the package's ``__init__``)
FLOORS: tuple[tuple[str, ...], ...] = (
    ("", "typing", "exit_codes", "msg", "srv", "action"),   # the ground: the version, array types, exit
                                                            # codes, the interfaces the build generates
    ("basics",),                              # the ground floor every room uses: timebase, records, ROS YAML
    ("params", "bag"),                        # the parameter schema; the bag format
    ("models", "control", "monitor"),         # physics: plants; controllers and profiles; the TCP monitor
    ("sim",),                                 # machines, their stages, the schedule, the compiled loops
    ("description",),                         # the robot descriptions (xacro, kinematics) of the machines
    ("analysis", "graph", "param_client"),    # offline analysis; the node graph's names; the parameter client
    ("sweep", "launcher", "nodes", "launch_description"),   # the launch file's suite, robot_state_publisher
    ("bringup",),                             # the ros2_control bring-up, on launch_description
    ("rooms", "cli"),                         # the command on top (and this table, which imports nothing)
)

#: imports that break the contract today, each (importer, imported module) with why; the check
#: accepts them and fails when one is gone (take it out of this list) or a new one appears
DEBTS: tuple[tuple[str, str, str], ...] = ()

#: the module whose imports make the launch path, and the rooms it must not reach
LAUNCH_PATH_ROOT = "launch_description"
OFFLINE_ROOMS = ("analysis", "sweep", "cli")


def floor_of(room: str) -> int:
    """The floor of ``room``; KeyError for a room the table does not know."""
    for i, rooms in enumerate(FLOORS):
        if room in rooms:
            return i
    raise KeyError(room)
