"""Print a machine's URDF: ``python -m feed_axis_sim.description CONFIG [--params-file F ...] [--ros2-control]``."""
from __future__ import annotations

import argparse
import sys

from feed_axis_sim.description.model import render
from feed_axis_sim.params import ParameterError, load_run_config


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m feed_axis_sim.description", description=__doc__)
    ap.add_argument("config", help="the machine's parameter file")
    ap.add_argument("--params-file", action="append", default=[], help="a parameter file applied over it")
    ap.add_argument("--ros2-control", action="store_true", help="with the TopicBasedSystem block")
    ap.add_argument("--joint-commands-topic", default="joint_commands")
    ap.add_argument("--joint-states-topic", default="joint_states")
    a = ap.parse_args(argv)
    try:
        cfg = load_run_config(a.config, a.params_file)
        sys.stdout.write(render(cfg, a.ros2_control, a.joint_commands_topic, a.joint_states_topic))
    except ParameterError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
